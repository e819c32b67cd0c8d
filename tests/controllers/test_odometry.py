"""Wheel speed measurement across encoder wrap, and dead reckoning."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from controllers.kinematics import wheel_speeds
from controllers.odometry import DeadReckoning, WheelSpeedMeter, encoder_delta

R = 0.085
K = 2 * math.pi * 0.029 / 1200  # m per count


@given(st.integers(0, 0xFFFF), st.integers(-0x8000, 0x7FFF))
def test_encoder_delta_survives_the_16_bit_wrap(start: int, moved: int) -> None:
    assert encoder_delta((start + moved) & 0xFFFF, start) == moved


def test_meter_primes_then_measures_speed_and_travel() -> None:
    meter = WheelSpeedMeter(K)
    meter.measure((65530, 10, 0), 0)
    assert (meter.v1, meter.v2, meter.v3) == (0.0, 0.0, 0.0)
    meter.measure((20, 0, 65436), 20)  # +26, -10, -100 counts in 20 ms
    assert (meter.v1, meter.v2, meter.v3) == pytest.approx(
        (26 * K / 0.02, -10 * K / 0.02, -100 * K / 0.02))
    assert meter.take_travel() == pytest.approx((26 * K, -10 * K, -100 * K))
    assert meter.take_travel() == (0.0, 0.0, 0.0)


def test_meter_keeps_travel_until_taken() -> None:
    meter = WheelSpeedMeter(K)
    meter.measure((0, 0, 0), 0)
    meter.measure((10, 0, 0), 20)
    meter.measure((30, 0, 0), 40)  # dead reckoning skipped a period: nothing is lost
    assert meter.take_travel()[0] == pytest.approx(30 * K)
    assert meter.v1 == pytest.approx(20 * K / 0.02)  # speed is the latest interval's


def _drive(odometry: DeadReckoning, vf: float, vn: float, omega: float, seconds: float,
           dt: float = 0.02) -> None:
    for _ in range(round(seconds / dt)):
        v1, v2, v3 = wheel_speeds(vf, vn, omega, R)
        odometry.advance(v1 * dt, v2 * dt, v3 * dt)


def test_straight_line_in_a_turned_robot_frame() -> None:
    odometry = DeadReckoning(R, 1.0, 2.0, math.pi / 2)
    _drive(odometry, 0.5, 0.0, 0.0, 2.0)  # forward, facing +y
    assert odometry.pose == pytest.approx((1.0, 3.0, math.pi / 2), abs=1e-9)
    _drive(odometry, 0.0, 0.5, 0.0, 2.0)  # to the left, facing +y: towards -x
    assert odometry.pose == pytest.approx((0.0, 3.0, math.pi / 2), abs=1e-9)


def test_spin_on_the_spot_and_heading_wrap() -> None:
    odometry = DeadReckoning(R, 0.0, 0.0, 0.0)
    _drive(odometry, 0.0, 0.0, math.pi, 1.5)  # 270 deg CCW
    x, y, theta = odometry.pose
    assert (x, y) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert theta == pytest.approx(-math.pi / 2)


@given(st.floats(0.1, 1.5), st.floats(0.5, 4.0))
def test_arc_closes_a_circle(speed: float, omega: float) -> None:
    odometry = DeadReckoning(R, 0.0, 0.0, 0.0)
    period = 2 * math.pi / omega
    steps = 200
    dt = period / steps
    _drive(odometry, speed, 0.0, omega, period, dt)
    x, y, theta = odometry.pose
    radius = speed / omega
    assert math.hypot(x, y) < 1e-3 * radius  # midpoint rule: second-order accurate
    assert math.remainder(theta, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
