"""The team server's last act: every robot told to stop and hold where it is (issue 19)."""

import math

import numpy as np
import pytest

from controllers import FirmwareConfig
from controllers.packet_types import KICK_NONE, VALID_BALL, VALID_TARGET
from controllers.packets import StatusPacket, decode_command
from fieldlink.clock import ScaledClock
from fieldlink.field_team import STOP_REPEATS, stop_command, stop_robots
from fieldlink.simulated_field import FIELD_WATCHDOG_MS, SimulatedField
from teamserver.client import RobotClient


class Wire:
    """A transport that keeps what was written; ``broken``: every write fails."""

    def __init__(self, broken: bool = False) -> None:
        self.written: list[bytes] = []
        self.broken = broken

    def write(self, data: bytes) -> None:
        if self.broken:
            raise OSError(5, "Input/output error")
        self.written.append(data)

    def read(self) -> bytes:
        return b""

    def ready(self) -> bool:
        return True


def _status(x: float, y: float, theta: float) -> StatusPacket:
    return StatusPacket(2.0, 1.0, 0.0, x, y, theta, 5, 2, False, 9)


def _client(wire: Wire, status=None, vision=None) -> RobotClient:
    client = RobotClient(0, wire)
    client.set_target(2.0, 1.0, 0.0)  # driving somewhere, kicking when it has the ball
    client.set_ball(dribbler=9, kick_force=5, kick="on_ball")
    client.status = status
    client.vision = vision
    return client


def test_the_stop_holds_the_robot_where_it_reports_itself() -> None:
    client = _client(Wire(), status=_status(0.4, -0.3, 1.0), vision=(0.5, -0.2, 0.9))
    packet = stop_command(client)
    assert packet.validity == VALID_TARGET | VALID_BALL
    assert (packet.target_x, packet.target_y, packet.target_theta) == (0.4, -0.3, 1.0)
    assert (packet.dribbler, packet.kick_force, packet.kick_command) == (0, 0, KICK_NONE)


def test_without_a_status_the_stop_holds_where_vision_saw_it() -> None:
    packet = stop_command(_client(Wire(), vision=(0.5, -0.2, 0.9)))
    assert (packet.target_x, packet.target_y, packet.target_theta) == (0.5, -0.2, 0.9)


def test_with_no_pose_known_the_stop_is_the_ball_handling_alone() -> None:
    packet = stop_command(_client(Wire(), status=_status(math.nan, 0.0, 0.0)))
    assert packet.validity == VALID_BALL and packet.dribbler == 0


def test_every_robot_gets_its_stop_even_when_another_port_fails() -> None:
    good, broken, far = Wire(), Wire(broken=True), Wire()
    clients = {"blue_0": _client(broken, status=_status(0.1, 0.1, 0.0)),
               "blue_1": _client(good, status=_status(-1.0, 0.5, -2.0)),
               "x": _client(far, status=_status(25.0, 0.0, 0.0))}  # beyond the packet's ±10 m
    written = stop_robots(clients, ScaledClock(speed=10.0))
    assert written == {"blue_0": 0, "blue_1": STOP_REPEATS, "x": STOP_REPEATS}
    stops = [decode_command(frame) for frame in good.written]
    assert len(stops) == STOP_REPEATS
    for stop in stops:
        assert stop.validity == VALID_TARGET | VALID_BALL
        assert (stop.target_x, stop.target_y) == pytest.approx((-1.0, 0.5), abs=1e-3)
        assert stop.target_theta == pytest.approx(-2.0, abs=0.01)
        assert (stop.dribbler, stop.kick_command) == (0, KICK_NONE)
    assert {decode_command(f).validity for f in far.written} == {VALID_BALL}
    # The clients keep the stop: a command sent after it says the same.
    assert clients["blue_1"].target == (-1.0, 0.5, -2.0)
    assert clients["blue_1"].ball.dribbler == 0


def test_the_simulated_fields_firmware_has_its_watchdog_on(tmp_path, vision_address) -> None:
    with SimulatedField([tmp_path / "r"], address=vision_address) as field:
        assert field.arena.firmwares[0].config.link.watchdog_ms == FIELD_WATCHDOG_MS
    with SimulatedField([tmp_path / "r"], address=vision_address,
                        firmware=FirmwareConfig()) as paper:
        assert paper.arena.firmwares[0].config.link.watchdog_ms is None


@pytest.mark.timeout(60)
def test_a_robot_told_to_stop_mid_move_stops_and_holds(tmp_path, vision_address) -> None:
    from fieldlink.field_robot import FieldRobot
    from fieldlink.serial_transport import SerialParams, SerialTransport
    from fieldlink.vision_udp import VisionReceiver

    # The paper's firmware (no watchdog): only the stop command can stop it.
    field = SimulatedField([tmp_path / "robot"], address=vision_address,
                           firmware=FirmwareConfig())
    clock = ScaledClock()
    with field, SerialTransport(SerialParams(str(tmp_path / "robot"))) as transport, \
            VisionReceiver(vision_address, field.ids, clock.now_ms) as receiver:
        field.start()
        robot = FieldRobot(transport, receiver, clock)
        assert robot.wait_ready(3000)
        robot.client.set_target(1.5, 0.0, 0.0)
        robot.advance_ms(700)  # under way, well short of 1.5 m
        x_then = field.arena.world.robot_pose(0)[0]
        assert 0.1 < x_then < 1.2
        assert stop_robots({"r": robot.client}, clock) == {"r": STOP_REPEATS}
        farthest = x_then
        for _ in range(60):  # 3 s with nothing more sent: it brakes, comes back and holds
            clock.sleep_until(clock.now_ms() + 50)
            farthest = max(farthest, field.arena.world.robot_pose(0)[0])
        firmware = field.arena.firmwares[0]
        x, y, _ = field.arena.world.robot_pose(0)
        speed = np.hypot(*field.arena.world.robot_velocity(0)[:2])
        field.stop()
    # The target is where it reported itself as the stop went out (a status packet's age
    # behind the truth); braking at the set point's rate from ~0.45 m/s overshoots ~0.16 m.
    assert abs(firmware.target[0] - x_then) < 0.1 and abs(firmware.target[1]) < 0.02
    assert farthest < firmware.target[0] + 0.25
    assert abs(x - firmware.target[0]) < 0.06 and abs(y) < 0.05 and speed < 0.1
    assert firmware.counters.watchdog_trips == 0
