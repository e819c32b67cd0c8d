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
    loose = Limits(max_wheel_speed=100.0, max_speed=100.0, max_spin=100.0)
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
