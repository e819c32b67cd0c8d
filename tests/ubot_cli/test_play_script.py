"""ubot_cli/play.py, the main job, end to end on a short match."""

import imageio.v3 as iio

from ubot_cli import play


def test_play_writes_a_video_and_returns_the_final_score(tmp_path) -> None:
    out = tmp_path / "match.gif"
    summary = play.main(["--blue", "random", "--yellow", "still", "--duration", "2",
                         "--headless", "--video", str(out), "--ppm", "30"])
    assert summary["match_time_s"] == 2.0 and len(summary["score"]) == 2
    frames = iio.imread(out)
    assert frames.shape[0] == 20 and frames.shape[-1] == 3  # 10 fps of match time


def test_play_without_video_writes_nothing(tmp_path) -> None:
    out = tmp_path / "match.mp4"
    summary = play.main(["--blue", "still", "--yellow", "still", "--duration", "1",
                         "--headless", "--no-video", "--video", str(out)])
    assert "video" not in summary and not out.exists()


def test_play_writes_the_video_at_the_rate_it_kept_frames(tmp_path) -> None:
    from PIL import Image

    out = tmp_path / "match.gif"
    # 3 fps asked: one frame every 3 decisions (0.3 s) is kept, so at --speed 2 each is 150 ms
    play.main(["--blue", "still", "--yellow", "still", "--duration", "1.8", "--headless",
               "--video", str(out), "--ppm", "20", "--video-fps", "3", "--speed", "2"])
    with Image.open(out) as gif:
        assert gif.n_frames == 6 and gif.info["duration"] == 150
    assert [p.name for p in tmp_path.iterdir()] == ["match.gif"]  # no temporary left
