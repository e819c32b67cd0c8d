"""ubot_cli/cli.py itself: one-line errors, exit codes, --debug, SIGTERM, output checks."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pytest

from tests.cli.cli_helpers import assert_usage_error, snapshot
from ubot_cli import cli


def test_argument_types_name_what_was_wrong() -> None:
    for parse, text, words in [(cli.positive_int, "0", "at least 1"),
                               (cli.positive_int, "1.5", "not an integer"),
                               (cli.positive_float, "nan", "not a finite number"),
                               (cli.positive_float, "-1", "> 0"),
                               (cli.non_negative_float, "-0.1", ">= 0"),
                               (cli.int_range(1, 9), "10", "1..9")]:
        with pytest.raises(argparse.ArgumentTypeError, match=words):
            parse(text)
    assert cli.positive_int("3") == 3 and cli.non_negative_float("0") == 0.0


def test_output_problems_are_found_without_creating_anything(tmp_path) -> None:
    (tmp_path / "file").write_text("x")
    assert cli.output_problem(tmp_path / "a" / "b.gif", suffixes=(".gif",)) is None
    assert "must end in .gif" in cli.output_problem(tmp_path / "b.png", suffixes=(".gif",))
    assert "is a folder" in cli.output_problem(tmp_path)
    assert "not a folder" in cli.output_problem(tmp_path / "file" / "x.gif")
    assert "not a folder" in cli.output_problem(tmp_path / "file", folder=True)
    assert cli.output_problem(tmp_path / "new" / "run", folder=True) is None
    assert "not writable" in cli.output_problem(Path("/proc/ubot/x.json"))  # even for root
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_write_atomically_leaves_the_old_file_when_it_fails(tmp_path, monkeypatch) -> None:
    path = tmp_path / "result.json"
    cli.write_atomically(path, "old")

    def full(*_args) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cli.os, "replace", full)
    with pytest.raises(OSError, match="No space"):
        cli.write_atomically(path, "new")
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["result.json"]


TOOL = '''
import sys, time
from ubot_cli import cli
def main(argv):
    p = cli.ArgumentParser(prog="t")
    p.add_argument("--n", type=cli.positive_int, default=1)
    p.add_argument("--what", default="ok")
    a = p.parse_args(argv)
    if a.what == "usage": raise cli.UsageError("--what: not like that")
    if a.what == "param":
        from ubot_env.referee import MatchRules
        MatchRules(duration_s=-1)
    if a.what == "crash": raise RuntimeError("boom")
    if a.what == "sleep":
        try:
            print("ready", flush=True); time.sleep(30)
        finally:
            open("cleaned", "w").close()
cli.run(main)
'''


@pytest.fixture
def script(tmp_path):
    (tmp_path / "tool_under_test.py").write_text(TOOL)
    return "tool_under_test"


def test_mistakes_are_one_line_and_exit_2(tool, script, tmp_path) -> None:
    before = snapshot(tmp_path)
    assert_usage_error(tool(script, "--n", "0"), "--n", "at least 1", before=before)
    assert_usage_error(tool(script, "--bogus"), "--bogus", before=before)
    assert_usage_error(tool(script, "--what", "usage"), "--what", before=before)
    assert_usage_error(tool(script, "--what", "param"), "duration_s", before=before)
    assert tool(script).returncode == 0


def test_a_crash_is_one_line_with_exit_1_and_debug_shows_the_traceback(tool, script) -> None:
    crash = tool(script, "--what", "crash")
    assert crash.returncode == 1 and crash.stderr_lines == [
        "error: RuntimeError: boom (run again with --debug for the traceback)"]
    debug = tool(script, "--what", "crash", "--debug")
    assert debug.returncode == 1 and "Traceback" in debug.stderr


def test_sigterm_runs_the_clean_up_and_exits_143(tmp_path) -> None:
    import signal
    import subprocess
    import sys

    from tests.cli.cli_helpers import ROOT
    (tmp_path / "tool_under_test.py").write_text(TOOL)
    proc = subprocess.Popen([sys.executable, "-m", "tool_under_test", "--what", "sleep"],
                            cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 143 and err.strip() == "error: stopped (SIGTERM)"
    assert (tmp_path / "cleaned").exists()
