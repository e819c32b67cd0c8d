"""ubot_cli/bench_lockstep.py: N arenas in one process three ways, a row each, the ratios
to "one after another" at the same N, and the figures in JSON."""

import json

import pytest

from ubot_cli import bench_lockstep, cli
from ubot_env.benchmark import ARENA_MODES


def test_every_size_and_way_is_a_row_with_its_ratio(tmp_path, capsys) -> None:
    figures = tmp_path / "lockstep.json"
    with pytest.raises(SystemExit) as stop:
        cli.run(bench_lockstep.main, ["--sizes", "1", "2", "--ticks", "5", "--rounds", "2",
                                      "--json", str(figures)])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    saved = json.loads(figures.read_text())
    rows = saved["rows"]
    assert set(rows) == {f"N={n} {mode}" for n in (1, 2) for mode in ARENA_MODES}
    for name, row in rows.items():
        assert name in out
        assert row["rtf_median"] > 0
        assert row["rtf_per_match"] == pytest.approx(row["rtf_median"] / row["n"])
    assert rows["N=2 one after another"]["ratio"] == pytest.approx(1.0)
    assert saved["cpu"] and saved["rounds"] == 2 and saved["ticks"] == 5


def test_a_core_it_may_not_use_is_a_usage_error(capsys) -> None:
    with pytest.raises(SystemExit) as stop:
        bench_lockstep.main(["--core", "100000"])
    assert stop.value.code == cli.USAGE_ERROR
    assert "--core: 100000 is not one this process may run on" in capsys.readouterr().err
