"""The simulated field: a U-bot behind a pseudo-terminal and the SSL-Vision feed, driven as
hardware is, with the field's own transport, receiver and clock."""

import dataclasses
import os

import pytest

from fieldlink.clock import ScaledClock
from fieldlink.field_robot import FieldRobot
from fieldlink.serial_transport import SerialParams, SerialTransport
from fieldlink.simulated_field import PtyPort, SimulatedField
from fieldlink.vision_udp import VisionReceiver
from tests.fieldlink.field_helpers import wait_for


def test_pty_port_is_a_stable_path_to_a_fresh_terminal(tmp_path) -> None:
    port = PtyPort(tmp_path / "dev" / "rfcomm0")
    try:
        first = port.device
        assert port.path.is_symlink() and os.readlink(port.path) == first
        port.drop()
        assert not port.up and not port.path.exists()
        port.write(b"#lost.")
        assert port.bytes_dropped == 6 and port.read() == b""
        port.restore()
        assert port.up and os.readlink(port.path) == port.device
    finally:
        port.close()


@pytest.fixture
def one_robot(tmp_path, vision_address):
    """A simulated robot at the centre facing +x, its port, its vision feed, a team
    server's end of both."""
    field = SimulatedField([tmp_path / "robot"], address=vision_address, vision="ssl")
    clock = ScaledClock()
    transport = SerialTransport(SerialParams(str(tmp_path / "robot"), reconnect_interval=0.05))
    receiver = VisionReceiver(vision_address, field.ids, clock.now_ms)
    field.start()
    try:
        assert transport.wait_connected(2.0)
        robot = FieldRobot(transport, receiver, clock)
        assert robot.wait_ready(2000)
        yield field, robot
    finally:
        field.close()
        transport.close()
        receiver.close()


def test_a_move_over_the_port_with_vision_over_udp(one_robot) -> None:
    field, robot = one_robot
    robot.client.set_target(0.5, 0.0, 0.0)
    robot.advance_ms(2000)  # the paper's 0.5 m move takes up to 1.7 s
    x, y, theta = field.arena.world.robot_pose(0)
    assert abs(x - 0.5) < 0.05 and abs(y) < 0.05
    status = robot.client.status
    assert abs(status.x - 0.5) < 0.05  # the robot's own report, over the port
    assert robot.frames > 0.8 * 60 * 2  # 60 fps, a few dropped by the profile
    counters = field.arena.firmwares[0].counters
    assert counters.frames_dropped == {} and counters.junk_bytes == 0
    assert counters.frames_ok["command"] > 0.9 * 60 * 2
    assert counters.vision_applied > 0
    assert robot.client.parser.dropped == {}
    assert field.max_lag_ms < 50


def test_a_tuning_session_over_the_port(one_robot) -> None:
    field, robot = one_robot
    session = robot.tuning_session()
    gains = session.read_gains("w1")
    faster = dataclasses.replace(gains, kp=gains.kp * 2)
    session.set_gains("w1", faster)
    assert field.arena.firmwares[0].gains("w1") == faster  # the robot runs them
    response = session.step_test("w1", 0.8, 0.8)  # the wheel pushes the robot along
    assert len(response.samples) == 40 and response.lost_samples == 0
    assert response.samples[-1].measurement == pytest.approx(0.8, abs=0.15)


def test_the_link_drops_and_the_team_server_gets_the_robot_back(one_robot) -> None:
    field, robot = one_robot
    transport = robot.client.transport
    robot.client.set_target(0.3, 0.3, 0.0)
    robot.advance_ms(200)
    field.ports[0].drop()
    robot.advance_ms(300)
    assert not transport.connected
    statuses = robot.client.counters.statuses
    field.ports[0].restore()
    # the transport's reconnect runs on wall time: a loaded machine (CI beside a training
    # run) can take longer than wait_for's default 2 s
    assert wait_for(lambda: robot.advance_ms(20) or (
        transport.connected and robot.client.counters.statuses > statuses + 5), timeout=15.0)
    assert transport.counters.reconnects == 1
    robot.advance_ms(1500)
    x, y, _ = field.arena.world.robot_pose(0)
    assert abs(x - 0.3) < 0.05 and abs(y - 0.3) < 0.05  # it got there, link or not
