"""A robot file (robot.json from ubot_cli.calibrate) is accepted by every tool and env: the
2v2 env's ``robots=``, play, evaluate, reproduce_paper and tune_pid (issue 18, part 4)."""

from __future__ import annotations

import dataclasses
import json

import pytest

from tests.cli.cli_helpers import assert_usage_error, snapshot
from ubot_env.manufacturing import ManufacturingTolerances
from ubot_env.params import MotorParams, RobotParams
from ubot_env.sysid.robot_file import read_robot_file, robot_file_text

# A robot unlike the design: heavier, with stronger motors, and no spread (it is one robot).
THEIRS = dataclasses.replace(RobotParams(), mass=2.9, motor=MotorParams(ke=0.0118, kt=0.0118),
                             tolerances=ManufacturingTolerances.none())


@pytest.fixture
def robot_json(tmp_path):
    path = tmp_path / "robot.json"
    path.write_text(robot_file_text(THEIRS))
    return path


def test_the_env_takes_a_robot_file_for_every_robot(robot_json) -> None:
    from ubot_env.soccer import UbotSoccer2v2

    for robots in (str(robot_json), robot_json, [robot_json] * 4):
        env = UbotSoccer2v2(robots=robots)
        env.reset(seed=0)
        built = env.arena.world.robot_params
        assert len(built) == 4 and all(r.mass == 2.9 and r.motor.ke == 0.0118 for r in built)
        env.close()


def test_a_bad_robot_file_in_the_env_names_the_file(tmp_path) -> None:
    from controllers.param_checks import ParameterError
    from ubot_env.soccer import UbotSoccer2v2

    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "ubot-robot"')
    with pytest.raises(ParameterError, match="bad.json: not JSON"):
        UbotSoccer2v2(robots=bad)
    with pytest.raises(ParameterError, match="need 4"):
        UbotSoccer2v2(robots=[bad] * 3)


@pytest.mark.parametrize("tool", ["ubot_cli.play", "ubot_cli.evaluate", "ubot_cli.reproduce_paper",
                                  "ubot_cli.tune_pid"])
def test_every_tool_refuses_a_bad_robot_file_at_once(tool, tmp_path) -> None:
    from tests.cli.cli_helpers import run_tool

    (tmp_path / "broken.json").write_text(json.dumps({"format": "ubot-robot", "version": 99}))
    before = snapshot(tmp_path)
    for robot, words in (("broken.json", ["--robot", "broken.json"]),
                         ("missing.json", ["--robot", "missing.json"])):
        run = run_tool(tool, "--robot", robot, cwd=tmp_path)
        assert_usage_error(run, *words, before=before)


def test_play_and_evaluate_play_the_robot_of_the_file(tool, robot_json, tmp_path) -> None:
    play = tool("ubot_cli.play", "--robot", str(robot_json), "--blue", "baseline", "--yellow",
                "still", "--duration", "2", "--headless", "--no-video")
    assert play.returncode == 0, play.stderr
    run = tool("ubot_cli.evaluate", "--robot", str(robot_json), "--policy", "baseline",
               "--opponent", "still", "--matches", "2", "--duration", "2", "--no-gif",
               "--workers", "1", "--out", "ev")
    assert run.returncode == 0, run.stderr
    header = json.loads((tmp_path / "ev" / "matches.jsonl").read_text().splitlines()[0])
    assert header["config"]["robot"] == str(robot_json)


def test_a_tuning_study_is_for_one_robot(robot_json, tmp_path) -> None:
    from controllers.param_checks import ParameterError
    from ubot_env.tuning.search import SearchSetup

    design = SearchSetup()
    theirs = SearchSetup(robot=str(robot_json))
    assert theirs != design and theirs.robot_digest and design.robot_digest is None
    moved = tmp_path / "elsewhere.json"
    moved.write_bytes(robot_json.read_bytes())
    assert SearchSetup(robot=str(moved)) == theirs  # the contents count, not the path
    again = SearchSetup.from_attrs(theirs.to_attrs())  # as a worker rebuilds it
    assert again == theirs and again.make_env().robot.mass == 2.9
    robot_json.write_text(robot_file_text(dataclasses.replace(THEIRS, mass=3.0)))
    with pytest.raises(ParameterError, match="changed since the study began"):
        SearchSetup.from_attrs(theirs.to_attrs())
    assert read_robot_file(robot_json).mass == 3.0


def test_the_paper_protocol_runs_on_the_robot_of_the_file(tool, robot_json, tmp_path) -> None:
    run = tool("ubot_cli.reproduce_paper", "--robot", str(robot_json), "--tries", "2",
               "--vision", "ssl", "--sensitivity-tries", "0", "--out", "paper")
    # exit 1 says rows fall outside the paper's bands: they are the paper's robot's, not this one's
    assert run.returncode in (0, 1) and "Traceback" not in run.stderr, run.stderr
    report = json.loads((tmp_path / "paper" / "section4.json").read_text())
    assert report["robot"] == str(robot_json)
