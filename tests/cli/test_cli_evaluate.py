"""ubot_cli/evaluate.py as a user runs it: every mistake is one line and exit 2 before any
match, nothing written; a stopped evaluation keeps the matches it finished and
``--resume`` plays only the rest."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.cli.cli_helpers import (
    ROOT,
    assert_usage_error,
    ctrl_c_reaches_it,
    run_batch,
    snapshot,
)

TOOL = "ubot_cli.evaluate"
QUICK = ["--policy", "baseline", "--opponent", "still", "--duration", "2", "--workers", "1",
         "--bootstrap", "100"]


def _prepare(folder: Path) -> None:
    """The files a bad invocation finds in its folder."""
    (folder / "a_file").write_text("x")
    (folder / "fake.zip").write_text("no zip")
    held = folder / "held"  # an evaluation of baseline vs still, 2 matches of 2 s
    held.mkdir()
    (held / "matches.jsonl").write_text(json.dumps({"config": {
        "policy": "baseline", "opponent": "still", "matches": 2, "seed": 0, "vision": "ssl",
        "duration_s": 2.0}}) + "\n")
    (folder / "junk").mkdir()
    (folder / "junk" / "matches.jsonl").write_text("not json\n")
    (folder / "gif_is_folder" / "first_match.gif").mkdir(parents=True)


BAD = [
    ([], ["--policy", "required"]),
    (["--policy", "nobody"], ["--policy", "nobody"]),
    (["--policy", "baseline", "--opponent", "nobody"], ["--opponent", "nobody"]),
    (["--policy", "missing/policy.zip"], ["--policy", "missing/policy.zip"]),
    (["--policy", "fake.zip"], ["--policy", "fake.zip"]),
    (["--policy", "still", "--matches", "0"], ["--matches", "at least 1"]),
    (["--policy", "still", "--matches", "2.5"], ["--matches", "not an integer"]),
    (["--policy", "still", "--seed", "-1"], ["--seed"]),
    (["--policy", "still", "--duration", "-3"], ["--duration"]),
    (["--policy", "still", "--duration", "nan"], ["--duration", "finite"]),
    (["--policy", "still", "--workers", "0"], ["--workers"]),
    (["--policy", "still", "--vision", "x-ray"], ["--vision", "x-ray"]),
    (["--policy", "still", "--confidence", "1.2"], ["--confidence"]),
    (["--policy", "still", "--bootstrap", "0"], ["--bootstrap"]),
    (["--policy", "still", "--gif-fps", "0"], ["--gif-fps"]),
    (["--policy", "still", "--gif-speed", "-1"], ["--gif-speed"]),
    (["--policy", "still", "--ppm", "inf"], ["--ppm"]),
    (["--policy", "still", "--out", "a_file"], ["--out", "not a folder"]),
    (["--policy", "still", "--out", "a_file/sub"], ["--out", "not a folder"]),
    (["--policy", "still", "--out", "gif_is_folder"], ["--out", "is a folder"]),
    (["--policy", "still", "--out", "held"], ["--out", "--resume", "--overwrite"]),
    (["--policy", "baseline", "--opponent", "random", "--out", "held", "--resume"],
     ["--resume", "opponent"]),
    (["--policy", "baseline", "--opponent", "still", "--duration", "3", "--out", "held",
      "--resume"], ["--resume", "duration_s"]),
    (["--policy", "still", "--out", "junk", "--resume"], ["--resume", "matches.jsonl"]),
    (["--policy", "still", "--out", "held", "--resume", "--overwrite"], ["choose one"]),
    (["--policy", "still", "--bogus"], ["--bogus"]),
]


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    return run_batch(TOOL, [args for args, _ in BAD], tmp_path_factory.mktemp("bad"), _prepare)


@pytest.mark.parametrize("index", range(len(BAD)), ids=[" ".join(a) or "none" for a, _ in BAD])
def test_a_mistake_is_one_line_before_any_match(bad_runs, index) -> None:
    run, before = bad_runs[index]
    assert_usage_error(run, *BAD[index][1], before=before)


def test_an_unwritable_out_fails_before_any_match(tool, tmp_path) -> None:
    # /proc takes no new files, not even from root (a mode-0o500 folder would stop only
    # other users, and CI runs as root).
    before = snapshot(tmp_path)
    assert_usage_error(tool(TOOL, "--policy", "still", "--out", "/proc/ubot_eval",
                            cwd=tmp_path), "--out", "not writable", before=before)


def _records(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines()[1:] if line.strip()]


@pytest.mark.slow
@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stopped_evaluation_keeps_its_matches_and_resumes(tool, tmp_path, stop) -> None:
    args = [*QUICK, "--matches", "40", "--no-gif", "--out", "ev"]
    proc = subprocess.Popen([sys.executable, "-m", TOOL, *args], cwd=tmp_path,
                            env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            preexec_fn=ctrl_c_reaches_it)
    log = tmp_path / "ev" / "matches.jsonl"
    try:
        deadline = time.monotonic() + 90
        while len(_records(log)) < 2:
            assert time.monotonic() < deadline and proc.poll() is None, "no match finished"
            time.sleep(0.05)
        proc.send_signal(stop)
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 128 + stop, err
    kept = _records(log)
    assert 2 <= len(kept) < 40, "it should have stopped well before the end"
    report = json.loads((tmp_path / "ev" / "eval.json").read_text())
    assert report["complete"] is False and report["summary"]["matches"] == len(kept)
    assert sorted(m["index"] for m in report["matches"]) == sorted(m["index"] for m in kept)
    assert f"go on with: python -m {TOOL} " in err and "--resume" in err
    assert not [p for p in (tmp_path / "ev").iterdir() if p.name.startswith(".")]

    resumed = tool(TOOL, *args, "--resume", cwd=tmp_path, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f"({len(kept)} of them before, resumed)" in resumed.stdout
    final = json.loads((tmp_path / "ev" / "eval.json").read_text())
    assert "complete" not in final and final["summary"]["matches"] == 40
    assert [m["index"] for m in final["matches"]] == list(range(40))
    by_index = {m["index"]: m for m in final["matches"]}
    assert all(by_index[m["index"]] == m for m in kept), "kept matches were played again"


def test_a_stop_between_the_log_and_the_tally_still_reports_what_the_log_keeps(
        tmp_path, monkeypatch) -> None:
    # The window a SIGTERM once hit: the match's line written and synced, the run's list
    # not yet told. The report must count what the log keeps (what a resume goes on from).
    from ubot_cli import cli
    from ubot_cli import evaluate as tool_module

    synced = []

    def fsync_then_stop(fd: int) -> None:
        synced.append(fd)
        if len(synced) == 2:
            raise cli.Interrupted(signal.SIGTERM)

    monkeypatch.setattr(tool_module.os, "fsync", fsync_then_stop)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(cli.Interrupted):
        tool_module.main([*QUICK, "--matches", "6", "--no-gif", "--out", "ev"])
    _, kept = tool_module.read_matches(tmp_path / "ev" / "matches.jsonl")
    report = json.loads((tmp_path / "ev" / "eval.json").read_text())
    assert len(kept) == 2 and report["complete"] is False
    assert report["summary"]["matches"] == len(kept)
