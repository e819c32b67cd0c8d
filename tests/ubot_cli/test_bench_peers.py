"""ubot_cli/bench_peers.py: with its peers missing, it says so, how to get them, and still
measures and reports our own systems, exit 0."""

import json

import pytest

from ubot_cli import bench_peers, cli


def test_missing_peers_are_lines_and_our_rows_are_measured(tmp_path, capsys) -> None:
    figures = tmp_path / "peers.json"
    with pytest.raises(SystemExit) as stop:
        cli.run(bench_peers.main, ["--rounds", "2", "--round-seconds", "0.05",
                                   "--vmas-python", str(tmp_path / "no-venv/bin/python"),
                                   "--json", str(figures)])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert "rSoccer VSS-v0: not measured: no --rsoccer-python given; build it" in out
    assert "docs/performance.md" in out
    assert (f"VMAS football 2v2: not measured: {tmp_path}/no-venv/bin/python: no such file; "
            "install torch==2.13.0 first, then the 'peers' extra") in out
    assert "ubot/rSoccer" not in out and "ubot/VMAS" not in out
    assert "ubot 2v2 (env.step)" in out and "bare pymunk" in out
    saved = json.loads(figures.read_text())
    assert set(saved["systems"]) == {"ubot", "pymunk"}
    assert set(saved["missing"]) == {"vmas", "rsoccer"} and saved["ratios"] == {}
    ubot = saved["systems"]["ubot"]
    assert ubot["step_s"] == pytest.approx(0.1) and len(ubot["rtf_rounds"]) == 2
    assert 0 < ubot["rtf_min"] <= ubot["rtf_median"] <= ubot["rtf_max"]
    assert ubot["ratio_of_reference"] == pytest.approx(1.0)
    assert saved["systems"]["pymunk"]["step_s"] == pytest.approx(0.02)
    assert saved["cpu"] and saved["rounds"] == 2


def test_a_core_it_may_not_use_is_a_usage_error(capsys) -> None:
    with pytest.raises(SystemExit) as stop:
        bench_peers.main(["--core", "100000"])
    assert stop.value.code == cli.USAGE_ERROR
    assert "--core: 100000 is not one this process may run on" in capsys.readouterr().err
