"""The sim-to-real loop's parts (ubot_env.sysid.loop): each does what the benchmark needs,
quickly (the loop over ten robots is ``ubot_cli.bench_sim_to_real``)."""

import math

import pytest

from controllers.config import FirmwareConfig
from ubot_env.params import RobotParams
from ubot_env.sysid import experiment, loop, robot_file

pytest.importorskip("optuna", reason="needs the tune extra (optuna)")

HIDDEN = experiment.hidden_robot(3, RobotParams())
DEFAULTS = {name: FirmwareConfig().gains.of(name) for name in ("w1", "w2", "w3")}


def test_a_search_on_a_robot_file_returns_wheel_gains(tmp_path) -> None:
    path = tmp_path / "robot.json"
    path.write_text(robot_file.robot_file_text(loop.exact(HIDDEN)))
    tuned = loop.tune(path, "ssl", trials=2, seeds=(0,))
    assert set(tuned.gains) == {"w1", "w2", "w3"} and tuned.trials == 2
    assert len({tuned.gains[w] for w in ("w1", "w2", "w3")}) == 1  # one motor type
    assert math.isfinite(tuned.model_cost) and tuned.model_cost > 0


def test_gains_reach_the_hidden_robot_over_its_link() -> None:
    score = loop.score_on_robot(HIDDEN, DEFAULTS, "ssl", seeds=(0,))
    assert score["cost"] > 0 and score["worst"] == score["cost"]
    moves = loop.section4_on_robot(HIDDEN, DEFAULTS, "ssl", tries=1)
    assert moves["short_reached"] == 1 and moves["long_reached"] == 1
    assert 0.5 < moves["short_time"] < 3.0 and 2.5 < moves["long_time"] < 6.0
