"""Eq. 1-4: inverses, frame transforms, and the wheel layout from first principles."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from controllers.kinematics import (
    limit_planar_speed,
    limit_wheel_speeds,
    robot_to_world,
    robot_velocity,
    wheel_speeds,
    world_to_robot,
    wrap_angle,
)

R = 0.085
speed = st.floats(-3.0, 3.0)
spin = st.floats(-10.0, 10.0)
angle = st.floats(-50.0, 50.0)


@given(speed, speed, spin)
def test_eq1_inverts_eq2(vf: float, vn: float, omega: float) -> None:
    assert robot_velocity(*wheel_speeds(vf, vn, omega, R), R) == pytest.approx(
        (vf, vn, omega), abs=1e-9)


@given(speed, speed, speed)
def test_eq2_inverts_eq1(v1: float, v2: float, v3: float) -> None:
    assert wheel_speeds(*robot_velocity(v1, v2, v3, R), R) == pytest.approx(
        (v1, v2, v3), abs=1e-9)


@pytest.mark.parametrize("wheel_deg", [-60.0, 60.0, 180.0])
@given(vf=speed, vn=speed, omega=spin)
def test_each_wheel_speed_is_its_contact_velocity_along_its_drive_direction(
        wheel_deg: float, vf: float, vn: float, omega: float) -> None:
    a = math.radians(wheel_deg)
    contact = (vf - omega * R * math.sin(a), vn + omega * R * math.cos(a))
    expected = -math.sin(a) * contact[0] + math.cos(a) * contact[1]
    index = {-60.0: 0, 60.0: 1, 180.0: 2}[wheel_deg]
    assert wheel_speeds(vf, vn, omega, R)[index] == pytest.approx(expected, abs=1e-9)


def test_sign_conventions() -> None:
    assert wheel_speeds(0.0, 0.0, 1.0, R) == pytest.approx((R, R, R))  # all positive: CCW
    v1, v2, v3 = wheel_speeds(1.0, 0.0, 0.0, R)  # forward: front wheels opposite, rear idle
    assert v1 > 0 > v2 and v3 == pytest.approx(0.0)
    assert wheel_speeds(0.0, 1.0, 0.0, R) == pytest.approx((0.5, 0.5, -1.0))  # to the left


@given(speed, speed, spin, angle)
def test_frame_transforms_are_inverse_rotations(vx: float, vy: float, omega: float,
                                                theta: float) -> None:
    vf, vn, w = world_to_robot(vx, vy, omega, theta)
    assert w == omega
    assert math.hypot(vf, vn) == pytest.approx(math.hypot(vx, vy), abs=1e-9)
    assert robot_to_world(vf, vn, w, theta) == pytest.approx((vx, vy, omega), abs=1e-9)


def test_robot_facing_up_the_y_axis_drives_forward_along_world_y() -> None:
    assert robot_to_world(1.0, 0.0, 0.0, math.pi / 2) == pytest.approx((0.0, 1.0, 0.0))
    assert world_to_robot(1.0, 0.0, 0.0, math.pi / 2) == pytest.approx((0.0, -1.0, 0.0))


@given(st.floats(-1e4, 1e4))
def test_wrap_angle_is_the_same_angle_in_range(a: float) -> None:
    w = wrap_angle(a)
    assert -math.pi <= w < math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_wrap_angle_stays_in_range_however_far_out(a: float) -> None:
    # far out the subtraction cancels: 8.1e15 rad once came back as -4.0
    assert -math.pi <= wrap_angle(a) < math.pi
    assert -math.pi <= wrap_angle(8085362553375199.0) < math.pi


@given(speed, speed, speed, st.floats(0.1, 2.0))
def test_wheel_limit_scales_all_three_alike(v1: float, v2: float, v3: float,
                                            limit: float) -> None:
    out = limit_wheel_speeds(v1, v2, v3, limit)
    assert max(map(abs, out)) <= limit + 1e-12
    peak = max(abs(v1), abs(v2), abs(v3))
    scale = 1.0 if peak <= limit else limit / peak
    assert out == pytest.approx((v1 * scale, v2 * scale, v3 * scale))


@given(speed, speed, st.floats(0.1, 2.0))
def test_planar_limit_keeps_direction(vx: float, vy: float, limit: float) -> None:
    ox, oy = limit_planar_speed(vx, vy, limit)
    assert math.hypot(ox, oy) <= limit + 1e-12
    assert ox * vy == pytest.approx(oy * vx, abs=1e-12)  # parallel
    assert ox * vx + oy * vy >= 0.0  # same way


def test_the_wheel_limit_takes_its_peak_exactly_as_max_would():
    """limit_wheel_speeds finds the peak with comparisons, not the max builtin: the same
    peak, so the same scale and the same bits, NaN, infinities and signed zeros included."""
    import itertools

    values = [0.0, -0.0, 0.7, -0.7, 2.5, -3.0, math.nan, math.inf, -math.inf, 1e-300]

    def reference(v1, v2, v3, limit):
        peak = max(abs(v1), abs(v2), abs(v3))
        if peak <= limit:
            return (v1, v2, v3)
        scale = limit / peak
        return (v1 * scale, v2 * scale, v3 * scale)

    for v1, v2, v3 in itertools.product(values, repeat=3):
        ours, theirs = limit_wheel_speeds(v1, v2, v3, 1.0), reference(v1, v2, v3, 1.0)
        assert [(math.isnan(a), math.copysign(1.0, a), a if not math.isnan(a) else 0.0)
                for a in ours] == \
            [(math.isnan(b), math.copysign(1.0, b), b if not math.isnan(b) else 0.0)
             for b in theirs], (v1, v2, v3)
