"""ubot_cli/play.py: every bad invocation is one line naming the option, exit 2, before the
env is built or the match runs, and nothing is written (issue 19)."""

from __future__ import annotations

import pytest

from tests.cli.cli_helpers import assert_usage_error, run_batch

# (arguments, words the one line must hold); each is one distinct user mistake
BAD_PLAY = [
    (["--ppm", "0"], ["--ppm", "> 0"]),
    (["--ppm", "5"], ["--ppm", "10..200"]),
    (["--speed", "0"], ["--speed", "> 0"]),
    (["--speed", "1e6"], ["--speed", "at most"]),
    (["--video-fps", "-2"], ["--video-fps", "> 0"]),
    (["--video-fps", "50"], ["--video-fps", "at most 10"]),
    (["--video", "match.avi"], ["--video", "match.avi", ".gif or .mp4"]),
    (["--video", "afile/match.gif"], ["--video", "not a folder"]),
    (["--video", "out.gif"], ["--video", "is a folder"]),
    (["--video", "m.gif", "--speed", "20"], ["--video", "GIF", "50 frames/s"]),
    (["--duration", "0"], ["--duration", "> 0"]),
    (["--duration", "0.01"], ["--duration", "20 ms ticks"]),
    (["--seed", "-1"], ["--seed", ">= 0"]),
    (["--vision", "xray"], ["--vision", "xray"]),
    (["--blue", "nosuch"], ["--blue", "nosuch"]),
    (["--blue", "still", "--yellow", "missing.zip"], ["--yellow", "missing.zip"]),
    (["--blue", "still", "--yellow", "garbage.zip"], ["--yellow", "garbage.zip"]),
    (["--bogus"], ["--bogus"]),
]


def _scratch(folder) -> None:
    (folder / "afile").write_text("a file, not a folder")
    (folder / "out.gif").mkdir()
    (folder / "garbage.zip").write_bytes(b"not a policy")


@pytest.fixture(scope="module")
def play_runs(tmp_path_factory):
    # blue the baseline (a later --blue wins): these are option mistakes, not a missing extra
    # (the default trained team needs the train extra, which tests/cli/test_cli_extras.py checks)
    return run_batch("ubot_cli.play", [["--headless", "--blue", "baseline", *args]
                                       for args, _ in BAD_PLAY],
                     tmp_path_factory.mktemp("play"), _scratch)


@pytest.mark.parametrize("index", range(len(BAD_PLAY)),
                         ids=[" ".join(args) for args, _ in BAD_PLAY])
def test_play_refuses_a_mistake_at_once(play_runs, index) -> None:
    run, before = play_runs[index]
    assert_usage_error(run, *BAD_PLAY[index][1], before=before)


def test_play_no_video_skips_the_video_checks(tool, tmp_path) -> None:
    run = tool("ubot_cli.play", "--headless", "--blue", "still", "--yellow", "still",
               "--duration", "0.2", "--no-video", "--video", "never.avi")
    assert run.returncode == 0, run.stderr
    assert not (tmp_path / "out").exists() and not (tmp_path / "never.avi").exists()
