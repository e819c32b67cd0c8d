"""The other tools (bench*, soak, fault_table, demo_physics, build_native): every bad
invocation is one line naming the option, exit 2, before any benchmark, soak or simulation
runs, and nothing is written (issue 19)."""

from __future__ import annotations

import pytest

from tests.cli.cli_helpers import assert_usage_error, run_batch
from ubot_cli import fault_table

# (tool, arguments, words the one line must hold); each is one distinct user mistake
BAD_TOOLS = [
    ("ubot_cli.bench", ["--seconds", "0"], ["--seconds", "> 0"]),
    ("ubot_cli.bench", ["--seconds", "0.5"], ["--seconds", "at least 1"]),
    ("ubot_cli.bench", ["--repeats", "0"], ["--repeats", "at least 1"]),
    ("ubot_cli.bench", ["--json", "figures.txt"], ["--json", ".json"]),
    ("ubot_cli.bench", ["--profile", "afile/p.html"], ["--profile", "not a folder"]),
    ("ubot_cli.bench_physics", ["--ticks", "0"], ["--ticks", "at least 1"]),
    ("ubot_cli.bench_arena", ["--json", "afile/a.json"], ["--json", "not a folder"]),
    ("ubot_cli.bench_env", ["--vision", "xray"], ["--vision", "xray"]),
    ("ubot_cli.bench_env", ["--seconds", "0.1"], ["--seconds", "at least 1"]),
    ("ubot_cli.bench_firmware", ["--periods", "0"], ["--periods", "at least 1"]),
    ("ubot_cli.bench_peers", ["--rounds", "0"], ["--rounds", "at least 1"]),
    ("ubot_cli.bench_peers", ["--json", "peers.txt"], ["--json", ".json"]),
    ("ubot_cli.bench_lockstep", ["--sizes", "4", "0"], ["--sizes", "at least 1"]),
    ("ubot_cli.bench_lockstep", ["--json", "lockstep.txt"], ["--json", ".json"]),
    ("ubot_cli.bench_instructions", ["--steps", "0"], ["--steps", "at least 1"]),
    ("ubot_cli.bench_instructions", ["--json", "counts.txt"], ["--json", ".json"]),
    ("ubot_cli.soak", ["--ticks", "0"], ["--ticks", "at least 1"]),
    ("ubot_cli.soak", ["--duration", "0.01"], ["--duration", "20 ms ticks"]),
    ("ubot_cli.soak", ["--blue", "nosuch"], ["--blue", "nosuch"]),
    ("ubot_cli.soak", ["--tolerance-mm", "-1"], ["--tolerance-mm", ">= 0"]),
    ("ubot_cli.soak", ["--json", "afile"], ["--json", ".json"]),
    ("ubot_cli.fault_table", ["--tries", "0"], ["--tries", "at least 1"]),
    ("ubot_cli.fault_table", ["--vision", "xray"], ["--vision", "xray"]),
    ("ubot_cli.demo_physics", ["--fps", "0"], ["--fps", "1..50"]),
    ("ubot_cli.demo_physics", ["--out", "demo.png"], ["--out", ".gif"]),
    ("ubot_cli.demo_physics", ["--seconds", "1000"], ["--seconds", "at most"]),
    ("ubot_cli.build_native", ["--status", "--if-stale"], ["--if-stale", "--status"]),
]


def _scratch(folder) -> None:
    (folder / "afile").write_text("a file, not a folder")


@pytest.fixture(scope="module")
def tool_runs(tmp_path_factory):
    return run_batch([m for m, _, _ in BAD_TOOLS], [a for _, a, _ in BAD_TOOLS],
                     tmp_path_factory.mktemp("tools"), _scratch)


@pytest.mark.parametrize("index", range(len(BAD_TOOLS)),
                         ids=[f"{m.split('.')[1]} {' '.join(a)}" for m, a, _ in BAD_TOOLS])
def test_tools_refuse_a_mistake_before_any_work(tool_runs, index) -> None:
    run, before = tool_runs[index]
    assert_usage_error(run, *BAD_TOOLS[index][2], before=before)
    assert not (run.cwd / "out").exists()


def test_fault_table_write_needs_its_block_before_running_a_fault(tmp_path, monkeypatch,
                                                                  capsys) -> None:
    doc = tmp_path / "reliability.md"
    doc.write_text("# no table markers here\n")
    monkeypatch.setattr(fault_table, "DOC", doc)
    monkeypatch.setattr(fault_table, "run_fault", lambda *a, **k: pytest.fail("ran a fault"))
    with pytest.raises(SystemExit) as stop:
        fault_table.main(["--write", "--vision", "lab"])
    assert stop.value.code == 2
    assert "--write" in capsys.readouterr().err and doc.read_text() == "# no table markers here\n"
