"""ubot_cli/tune_pid.py --port: the PID tuner on a robot behind a serial port and SSL-Vision
(a simulated one behind a pseudo-terminal)."""

import importlib.util
import json

import pytest

for _module in ("serial", "google.protobuf", "optuna", "control"):
    if importlib.util.find_spec(_module) is None:
        pytest.skip(f"needs {_module} (the field and tune extras)", allow_module_level=True)

from controllers import FirmwareConfig  # noqa: E402
from fieldlink.simulated_field import SimulatedField  # noqa: E402
from tests.fieldlink.field_helpers import loopback_vision_address  # noqa: E402
from ubot_cli import tune_pid  # noqa: E402
from ubot_env.shipped import TUNED_GAINS  # noqa: E402


@pytest.fixture
def robot(tmp_path):
    address = loopback_vision_address()
    field = SimulatedField([tmp_path / "robot"], address=address)
    with field:
        field.start()
        yield field, ["--port", str(tmp_path / "robot"), "--vision-address",
                      f"{address.host}:{address.port}"]


def test_apply_loads_gains_onto_the_robot(robot) -> None:
    field, port = robot
    tune_pid.main([*port, "--apply", "tuned"])
    wanted = FirmwareConfig.from_file(TUNED_GAINS).gains
    for loop in ("w1", "x", "th"):
        assert field.arena.firmwares[0].gains(loop) == wanted.of(loop)


@pytest.mark.timeout(60)
def test_identify_tunes_a_wheel_loop_by_its_step_test(robot, tmp_path) -> None:
    field, port = robot
    before = field.arena.firmwares[0].gains("w1")
    tune_pid.main([*port, "--identify", "simc", "--loops", "w1", "--out", str(tmp_path)])
    written = json.loads((tmp_path / "field_gains.json").read_text())["gains"]["w1"]
    now = field.arena.firmwares[0].gains("w1")
    assert now != before and now.kp == pytest.approx(written["kp"])
    assert 0.3 < now.kff < 1.0  # 1/K of a plant near the firmware's own 0.56
