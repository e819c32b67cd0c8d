"""Position control: world-frame PIDs -> robot frame -> wheel set points, within limits."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from controllers.config import FirmwareConfig, Limits
from controllers.kinematics import robot_to_world, robot_velocity
from controllers.motion import PositionController
from controllers.pid import PidGains

CFG = FirmwareConfig()
R = CFG.geometry.wheel_base


def _controller(limits: Limits = CFG.limits) -> PositionController:
    gains = PidGains(kp=2.0, output_limit=10.0)
    return PositionController(gains, gains, gains, limits, R)


@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(-math.pi, math.pi))
def test_the_wheels_drive_the_world_velocity_the_loops_ask_for(dx: float, dy: float,
                                                                theta: float) -> None:
    loose = Limits(max_wheel_speed=100.0, max_speed=100.0, max_spin=100.0,
                   max_acceleration=1e9, max_deceleration=1e9, max_angular_acceleration=1e9,
                   max_angular_deceleration=1e9)
    controller = _controller(loose)
    wheels = controller.update(dx, dy, theta + 0.1, 0.0, 0.0, theta, 0.02)
    vf, vn, omega = robot_velocity(*wheels, R)
    assert robot_to_world(vf, vn, omega, theta) == pytest.approx((2 * dx, 2 * dy, 0.2),
                                                                 abs=1e-9)


@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-3, 3), st.floats(-math.pi, math.pi))
def test_limits_hold_and_keep_the_direction(dx: float, dy: float, dtheta: float,
                                            theta: float) -> None:
    controller = _controller()
    wheels = controller.update(dx, dy, theta + dtheta, 0.0, 0.0, theta, 0.02)
    limits = CFG.limits
    assert max(map(abs, wheels)) <= limits.max_wheel_speed + 1e-9
    vf, vn, omega = robot_velocity(*wheels, R)
    vx, vy, _ = robot_to_world(vf, vn, omega, theta)
    assert math.hypot(vx, vy) <= limits.max_speed + 1e-9
    assert abs(omega) <= limits.max_spin + 1e-9
    assert vx * dy == pytest.approx(vy * dx, abs=1e-9)  # still heading for the target
    assert vx * dx + vy * dy >= -1e-12


def test_heading_error_takes_the_short_way() -> None:
    controller = _controller()
    wheels = controller.update(0.0, 0.0, math.radians(-170), 0.0, 0.0, math.radians(170), 0.02)
    assert sum(wheels) > 0.0  # CCW, through 180 deg


def _world_velocity(wheels, theta: float) -> tuple[float, float, float]:
    return robot_to_world(*robot_velocity(*wheels, R), theta)


def test_velocity_command_slews_at_the_acceleration_limit() -> None:
    controller = _controller()
    limits = CFG.limits
    speeds = []
    for _ in range(30):
        vx, vy, _ = _world_velocity(controller.update(3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.02), 0.0)
        speeds.append(vx)
    steps = [b - a for a, b in zip([0.0, *speeds], speeds, strict=False)]
    assert max(steps) == pytest.approx(limits.max_acceleration * 0.02)
    assert speeds[-1] == pytest.approx(min(limits.max_speed, 30 * limits.max_acceleration * 0.02))


def test_braking_slews_at_the_deceleration_limit_within_the_braking_curve() -> None:
    limits = CFG.limits
    controller = _controller()
    controller.vx = 1.5  # cruising, 0.3 m short of the target
    vx, _, _ = _world_velocity(controller.update(0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.02), 0.0)
    assert vx == pytest.approx(1.5 - limits.max_deceleration * 0.02)
    slow = _controller()
    slow.vx = 0.5
    vx, _, _ = _world_velocity(slow.update(0.02, 0.0, 0.0, 0.0, 0.0, 0.0, 0.02), 0.0)
    # The braking curve allows sqrt(2·a·0.02) ≈ 0.32 m/s, the slew 0.5 − 0.05.
    assert vx == pytest.approx(0.5 - limits.max_deceleration * 0.02)
    near = _controller()
    near.vx = 0.3
    vx, _, _ = _world_velocity(near.update(0.002, 0.0, 0.0, 0.0, 0.0, 0.0, 0.02), 0.0)
    assert vx == pytest.approx(max(0.004, 0.3 - limits.max_deceleration * 0.02))


def test_a_reversal_brakes_first() -> None:
    controller = _controller()
    controller.vx = 0.5
    vx, vy, _ = _world_velocity(controller.update(-2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.02), 0.0)
    assert vx == pytest.approx(0.5 - CFG.limits.max_deceleration * 0.02)
    assert vy == pytest.approx(0.0, abs=1e-12)


def test_turning_the_command_is_an_acceleration() -> None:
    controller = _controller()
    controller.vx = 1.0  # the target now lies straight to the side
    vx, vy, _ = _world_velocity(controller.update(0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.02), 0.0)
    a, d = CFG.limits.max_acceleration * 0.02, CFG.limits.max_deceleration * 0.02
    assert vx == pytest.approx(1.0 - d)  # the old direction brakes
    assert vy == pytest.approx(a)  # the new one speeds up


def test_spin_is_slewed_and_capped_by_its_braking_curve() -> None:
    limits = CFG.limits
    controller = _controller()
    _, _, w1 = _world_velocity(controller.update(0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.02), 0.0)
    assert w1 == pytest.approx(limits.max_angular_acceleration * 0.02)
    controller.omega = 6.0
    _, _, w2 = _world_velocity(controller.update(0.0, 0.0, 0.05, 0.0, 0.0, 0.0, 0.02), 0.0)
    assert w2 == pytest.approx(6.0 - limits.max_angular_deceleration * 0.02)
    controller.omega = 0.3
    _, _, w3 = _world_velocity(controller.update(0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.02), 0.0)
    cap = math.sqrt(2 * limits.max_angular_deceleration * 0.001)
    assert w3 == pytest.approx(max(0.3 - limits.max_angular_deceleration * 0.02, min(cap, 0.002)))
