"""scripts/play.py, the main job, end to end on a short match."""

import imageio.v3 as iio

from scripts import play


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
