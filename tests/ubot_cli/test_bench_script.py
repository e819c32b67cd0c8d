"""ubot_cli/bench.py, the one benchmark of the stack: it runs end to end on tiny sizes."""

import json

import pytest

import ubot_compiled as compiled
from ubot_cli import bench


@pytest.mark.slow
def test_bench_prints_every_row_and_writes_json_and_a_profile(tmp_path, capsys) -> None:
    out = bench.main(["--seconds", "1", "--repeats", "1", "--ppo-decisions", "1024",
                      "--vec-steps", "20", "--ppo-rollouts", "1",
                      "--profile", str(tmp_path / "p.html"), "--json", str(tmp_path / "b.json")])
    rows = out["rows"]
    plain = ["  the same, plain Python"] if compiled.state().active else []
    assert list(rows) == ["bare pymunk", "plant", "plant + 4 firmwares (Arena)",
                          "2v2 env, baseline actions", *plain, "2v2 env, random actions",
                          "PPO training (1 match)"]
    for row in rows.values():
        assert row["us_per_tick"] > 0 and row["ratio_to_bare"] >= 0.5
    assert rows["2v2 env, baseline actions"]["teams_us_per_tick"] > 0
    assert out["vec_env_steps_per_s_2"] > 0 and out["reset_ms"] > 0
    assert list(out["ppo_pure_recipe"]) == [row[0] for row in bench.RECIPE_ROWS]
    assert list(out["ppo_both_cores"]) == [row[0] for row in bench.RESIDUAL_ROWS]
    for rates in [*out["ppo_both_cores"].values(), *out["ppo_pure_recipe"].values()]:
        assert rates["collecting"] >= rates["overall"] > 0
    saved = json.loads((tmp_path / "b.json").read_text())
    assert saved["both_cores"]["vec_scaling"] == pytest.approx(out["vec_scaling"])
    assert (tmp_path / "p.html").stat().st_size > 1000
    printed = capsys.readouterr().out
    assert "UbotSoccer2v2.step" in printed and "goal: full 2v2 stack" in printed
    assert "overall, × SB3's loop: rollout_workers, 4 processes" in printed
    assert "goal: PPO against the baseline" in printed and "self-play" not in \
        printed.split("goal: PPO against the baseline")[1]
