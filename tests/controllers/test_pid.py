"""The PID: limits, anti-windup, filtered derivative on the measurement, gains as data."""

import math

import pytest

from controllers.pid import Pid, PidGains

DT = 0.02


def test_proportional_and_feed_forward() -> None:
    pid = Pid(PidGains(kp=2.0, kff=0.5, output_limit=10.0))
    assert pid.update(1.0, 0.25, DT) == pytest.approx(0.5 * 1.0 + 2.0 * 0.75)
    assert pid.output == pytest.approx(2.0)


def test_output_is_clamped_both_ways() -> None:
    pid = Pid(PidGains(kp=100.0, output_limit=1.5))
    assert pid.update(1.0, 0.0, DT) == 1.5
    assert pid.update(-1.0, 0.0, DT) == -1.5


def test_integral_accumulates_and_respects_its_limit() -> None:
    pid = Pid(PidGains(kp=0.0, ki=1.0, output_limit=10.0, integrator_limit=0.1))
    pid.update(1.0, 0.0, DT)
    assert pid.integral == pytest.approx(0.02)
    for _ in range(100):
        pid.update(1.0, 0.0, DT)
    assert pid.integral == pytest.approx(0.1)


def test_anti_windup_stops_integrating_into_saturation() -> None:
    gains = PidGains(kp=1.0, ki=5.0, output_limit=1.0, integrator_limit=100.0)
    pid = Pid(gains)
    for _ in range(200):  # a stalled plant: a large error for 4 s
        pid.update(10.0, 0.0, DT)
    assert pid.integral == pytest.approx(0.0)  # kp * e alone saturates: nothing wound up
    # Once the error reverses, the output leaves saturation at once.
    assert pid.update(0.0, 0.5, DT) < 0.0


def test_anti_windup_still_integrates_out_of_saturation() -> None:
    pid = Pid(PidGains(kp=0.0, ki=1.0, output_limit=1.0, integrator_limit=5.0))
    for _ in range(100):
        pid.update(1.0, 0.0, DT)  # integrates until the output saturates at 1.0
    assert pid.integral == pytest.approx(1.0, abs=0.03)
    before = pid.integral
    pid.update(0.0, 1.0, DT)  # negative error unwinds even while saturated
    assert pid.integral < before


def test_derivative_acts_on_the_measurement_so_set_point_steps_do_not_kick() -> None:
    pid = Pid(PidGains(kp=0.0, kd=1.0, output_limit=100.0))
    pid.update(0.0, 0.0, DT)
    assert pid.update(5.0, 0.0, DT) == 0.0  # the set point jumped: no kick
    assert pid.update(5.0, 0.1, DT) == pytest.approx(-0.1 / DT)  # the measurement rose


def test_derivative_filter_smooths_a_measurement_jump() -> None:
    raw = Pid(PidGains(kp=0.0, kd=1.0, output_limit=100.0))
    filtered = Pid(PidGains(kp=0.0, kd=1.0, tf=0.06, output_limit=100.0))
    for pid in (raw, filtered):
        pid.update(0.0, 0.0, DT)
    first = filtered.update(0.0, 0.1, DT)
    assert first == pytest.approx(raw.update(0.0, 0.1, DT) * DT / (0.06 + DT))
    assert filtered.update(0.0, 0.1, DT) < 0.0  # then decays towards zero
    assert abs(filtered.output) < abs(first)


def test_angular_pid_turns_the_short_way() -> None:
    pid = Pid(PidGains(kp=1.0, output_limit=10.0), angular=True)
    # From 170 deg to -170 deg is +20 deg, not -340 deg.
    out = pid.update(math.radians(-170.0), math.radians(170.0), DT)
    assert out == pytest.approx(math.radians(20.0))


def test_angular_derivative_ignores_the_wrap() -> None:
    pid = Pid(PidGains(kp=0.0, kd=1.0, output_limit=100.0), angular=True)
    pid.update(0.0, math.pi - 0.01, DT)
    assert pid.update(0.0, -math.pi + 0.01, DT) == pytest.approx(-0.02 / DT)


def test_set_gains_takes_effect_and_clamps_the_integrator() -> None:
    pid = Pid(PidGains(kp=0.0, ki=1.0, output_limit=10.0, integrator_limit=1.0))
    for _ in range(100):
        pid.update(1.0, 0.0, DT)
    pid.set_gains(PidGains(kp=2.0, ki=1.0, output_limit=10.0, integrator_limit=0.2))
    assert pid.integral == pytest.approx(0.2)
    assert pid.gains.kp == 2.0
    assert pid.update(0.0, 0.0, DT) == pytest.approx(0.2)


def test_reset_forgets_state() -> None:
    pid = Pid(PidGains(kp=1.0, ki=1.0, kd=1.0, output_limit=10.0))
    pid.update(1.0, 0.0, DT)
    pid.update(1.0, 0.5, DT)
    pid.reset()
    assert pid.integral == 0.0 and pid.output == 0.0
    assert pid.update(0.0, 3.0, DT) == pytest.approx(-3.0 - 3.0 * DT)  # no derivative yet


@pytest.mark.parametrize(("field", "value"), [
    ("kp", -1.0), ("ki", math.nan), ("kd", math.inf), ("tf", -0.1),
    ("output_limit", 0.0), ("integrator_limit", -1.0), ("kff", "0.5"),
])
def test_bad_gains_raise_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"PidGains.{field}"):
        PidGains(**{"kp": 1.0, field: value})  # type: ignore[arg-type]


def test_a_shifted_measurement_frame_causes_no_derivative_kick() -> None:
    pid = Pid(PidGains(kp=0.0, kd=1.0, output_limit=100.0))
    pid.update(0.0, 0.0, DT)
    pid.shift_measurement(0.5)  # vision moved the fused pose by 0.5 m
    assert pid.update(0.0, 0.5, DT) == 0.0
    assert pid.update(0.0, 0.52, DT) == pytest.approx(-0.02 / DT)
