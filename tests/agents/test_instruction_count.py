"""agents/instruction_count.py and ubot_cli/bench_instructions.py: instructions per env step
as callgrind counts them, the run with no steps taken off, for one checkout or several."""

from __future__ import annotations

import json
import stat
import sys
import textwrap
from pathlib import Path

import pytest

from agents import instruction_count as ic
from ubot_cli import bench_instructions, cli

ROOT = Path(__file__).resolve().parents[2]

CALLGRIND_TAIL = """==4242== Events    : Ir
==4242== Collected : 5329976420
==4242==
==4242== I   refs:      5,329,976,420
"""


def test_the_total_is_read_from_callgrinds_summary() -> None:
    assert ic.parse_collected(CALLGRIND_TAIL) == 5_329_976_420
    with pytest.raises(ic.InstructionCountError, match="no 'Collected' total"):
        ic.parse_collected("==1== valgrind: failed to start tool 'callgrind'\n")


@pytest.mark.parametrize("workload", sorted(ic.WORKLOADS))
def test_each_workload_plays_on_the_public_api(workload) -> None:
    # Without valgrind: the program a count runs, here for 3 steps after its warm-up.
    ic._run(Path(sys.executable), ROOT, workload, 3, None)


def _fake_valgrind(folder: Path) -> Path:
    """Runs the program it is given and reports 1,000,000 + 12,345 instructions a step."""
    tool = folder / "valgrind"
    tool.write_text(textwrap.dedent(f"""\
        #!{sys.executable}
        import subprocess, sys
        command = sys.argv[1:]
        assert command[0] == "--tool=callgrind", command
        program = [a for a in command if not a.startswith("--")]
        done = subprocess.run(program)
        steps = int(program[-1])
        sys.stderr.write(f"==7== Collected : {{1_000_000 + 12_345 * steps}}\\n")
        sys.exit(done.returncode)
        """))
    tool.chmod(tool.stat().st_mode | stat.S_IEXEC)
    return tool


def _checkout(folder: Path) -> Path:
    """A checkout whose .venv/bin/python is this interpreter (the packages from ROOT)."""
    checkout = folder / "checkout"
    (checkout / ".venv" / "bin").mkdir(parents=True)
    python = checkout / ".venv" / "bin" / "python"
    python.write_text(f'#!/bin/sh\nexec "{sys.executable}" "$@"\n')
    python.chmod(python.stat().st_mode | stat.S_IEXEC)
    for package in ("agents", "ubot_env", "controllers", "teamserver", "ubot_compiled"):
        (checkout / package).symlink_to(ROOT / package)
    return checkout


def test_the_count_per_step_takes_off_the_run_without_steps(tmp_path) -> None:
    count = ic.instructions_per_step(_checkout(tmp_path), "random", steps=4,
                                     valgrind=str(_fake_valgrind(tmp_path)))
    assert count.per_step == 12_345
    assert count.base == 1_000_000
    assert count.workload == "random" and count.steps == 4


def test_bad_arguments_and_missing_pieces_are_named(tmp_path, monkeypatch) -> None:
    with pytest.raises(ValueError, match="workload must be one of"):
        ic.instructions_per_step(ROOT, "chess")
    with pytest.raises(ValueError, match="steps must be >= 1"):
        ic.instructions_per_step(ROOT, "random", steps=0)
    with pytest.raises(ic.InstructionCountError, match="no .venv/bin/python"):
        ic.instructions_per_step(tmp_path, "random", valgrind="valgrind")
    monkeypatch.setattr(ic.shutil, "which", lambda name: None)
    with pytest.raises(ic.InstructionCountError, match="valgrind is not installed"):
        ic.instructions_per_step(ROOT, "random")


def test_the_tool_prints_a_row_per_checkout_with_the_ratio_to_the_first(tmp_path,
                                                                         capsys) -> None:
    checkout = _checkout(tmp_path)
    figures = tmp_path / "instructions.json"
    with pytest.raises(SystemExit) as stop:
        cli.run(bench_instructions.main,
                ["--checkout", str(checkout), str(checkout), "--workload", "random",
                 "--steps", "2", "--valgrind", str(_fake_valgrind(tmp_path)),
                 "--json", str(figures)])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    rows = json.loads(figures.read_text())["rows"]
    assert len(rows) == 1  # the same checkout twice is one row
    (row,) = rows.values()
    assert row["per_step"] == 12_345 and row["ratio"] == 1.0
    assert "12,345" in out


def test_a_checkout_without_its_venv_is_a_usage_error(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as stop:
        bench_instructions.main(["--checkout", str(tmp_path)])
    assert stop.value.code == cli.USAGE_ERROR
    assert "--checkout" in capsys.readouterr().err
