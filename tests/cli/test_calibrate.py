"""ubot_cli.calibrate with bad input: each a one-line error naming what is wrong, exit 2,
nothing written or changed."""

from __future__ import annotations

import json

import pytest

from tests.cli.cli_helpers import assert_usage_error, snapshot
from ubot_env.params import RobotParams
from ubot_env.sysid import experiment, log, robot_file


@pytest.fixture(scope="module")
def saved_log(tmp_path_factory):
    """A real log of the quick plan on the default simulated robot."""
    _, runner = experiment.sim_robot(experiment.hidden_robot(1), seed=4)
    record = runner.run(experiment.QUICK_PLAN)
    return log.log_text(record, {"robot": "sim-random", "seed": 1})


def test_a_truncated_log(tool, tmp_path, saved_log) -> None:
    lines = saved_log.splitlines()
    (tmp_path / "cut.csv").write_text("\n".join(lines[: len(lines) * 2 // 3]) + "\n")
    (tmp_path / "robot.json").write_text("{}")  # an older robot file, to stay as it is
    before = snapshot(tmp_path)
    run = tool("ubot_cli.calibrate", "--refit", "cut.csv", "--robot-out", "robot.json")
    assert_usage_error(run, "--refit", "cut.csv", "truncated", before=before)


def test_a_log_from_another_experiment(tool, tmp_path, saved_log) -> None:
    first, _, rest = saved_log.partition("\n")
    header = json.loads(first[len(log.HEADER_PREFIX):])
    header["experiment_id"] = "step-tests-1a2b3c"
    (tmp_path / "other.csv").write_text(log.HEADER_PREFIX + json.dumps(header) + "\n" + rest)
    (tmp_path / "plain.csv").write_text("t,setpoint,measurement,output\n0,0.8,0,1\n")
    before = snapshot(tmp_path)
    assert_usage_error(tool("ubot_cli.calibrate", "--refit", "other.csv"), "step-tests-1a2b3c",
                       "not one this code can fit", before=before)
    assert_usage_error(tool("ubot_cli.calibrate", "--refit", "plain.csv"),
                       "not an identification log", before=before)


def test_a_robot_that_does_not_answer(tool, tmp_path) -> None:
    before = snapshot(tmp_path)
    run = tool("ubot_cli.calibrate", "--port", str(tmp_path / "rfcomm9"), "--log-out",
               "run.csv", "--ready-timeout", "1")
    assert_usage_error(run, "--port", "rfcomm9", before=before)
    assert "no status packet" in run.stderr or "cannot open" in run.stderr


def test_a_log_is_never_replaced_and_a_bad_design_is_named(tool, tmp_path) -> None:
    (tmp_path / "run.csv").write_text("raw data\n")
    data = robot_file.robot_to_dict(RobotParams())
    data["robot"]["motor"]["resistanse"] = 2.0
    (tmp_path / "design.json").write_text(json.dumps(data))
    before = snapshot(tmp_path)
    assert_usage_error(tool("ubot_cli.calibrate", "--sim", "--log-out", "run.csv"),
                       "--log-out", "exists", before=before)
    assert_usage_error(tool("ubot_cli.calibrate", "--sim", "--design", "design.json"),
                       "--design", "robot.motor.resistanse is not a parameter", before=before)


@pytest.mark.slow
def test_refit_prints_the_fit_and_writes_a_robot_file(tool, tmp_path, saved_log) -> None:
    (tmp_path / "run.csv").write_text(saved_log)
    run = tool("ubot_cli.calibrate", "--refit", "run.csv", "--robot-out", "robot.json",
               timeout=300)
    assert run.returncode == 0, run.stderr
    assert "back_emf_1" in run.stdout and "not identifiable" in run.stdout
    robot = robot_file.read_robot_file(tmp_path / "robot.json")
    assert robot.tolerances.zero and not robot.build.exact
