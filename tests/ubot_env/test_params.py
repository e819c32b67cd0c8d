"""Parameter dataclasses: impossible values fail at construction, naming the field."""

import math

import pytest

from ubot_env.config import ParameterError, override
from ubot_env.params import (
    BallParams,
    DribblerParams,
    FieldParams,
    KickerParams,
    MotorParams,
    RobotParams,
    TimingParams,
    WheelParams,
)


@pytest.mark.parametrize(
    ("cls", "field", "value"),
    [
        (RobotParams, "mass", -1.0),
        (RobotParams, "mass", math.nan),
        (RobotParams, "front_offset", 0.2),
        (RobotParams, "wheel_base", 0.5),
        (RobotParams, "mouth_width", 0.5),
        (MotorParams, "resistance", 0.0),
        (MotorParams, "gear_efficiency", 1.5),
        (MotorParams, "encoder_cpr", 12.5),
        (WheelParams, "radius", -0.01),
        (BallParams, "rolling_deceleration", -0.4),
        (BallParams, "elasticity", 2.0),
        (FieldParams, "goal_width", 5.0),
        (FieldParams, "length", math.inf),
        (KickerParams, "profile", "turbo"),
        (KickerParams, "levels", 12),
        (DribblerParams, "grip_force", -1.0),
        (TimingParams, "substep_ms", 3),
        (TimingParams, "substep_ms", 0),
    ],
)
def test_bad_value_raises_naming_the_field(cls, field, value):
    with pytest.raises(ParameterError, match=rf"{cls.__name__}\.{field}"):
        cls(**{field: value})


def test_override_nested_and_unknown():
    robot = override(RobotParams(), mass=3.0, **{"motor.resistance": 2.5})
    assert robot.mass == 3.0 and robot.motor.resistance == 2.5
    assert RobotParams().motor.resistance == 2.2  # the default is untouched
    with pytest.raises(ParameterError, match="no field 'masss'"):
        override(RobotParams(), masss=3.0)
    with pytest.raises(ParameterError, match="MotorParams has no field 'ohms'"):
        override(RobotParams(), **{"motor.ohms": 3.0})
    with pytest.raises(ParameterError, match="MotorParams.resistance"):
        override(RobotParams(), **{"motor.resistance": -3.0})


def test_derived_values():
    motor = MotorParams()
    assert motor.counts_per_wheel_rev == pytest.approx(1200.0)  # brief: 64 CPR × 18.75
    assert motor.no_load_speed == pytest.approx(64.0)  # rad/s at the wheel, 12 V
    assert KickerParams().ball_speed(9) == pytest.approx(2.8)
    assert KickerParams(profile="2015").ball_speed(9) == pytest.approx(1.4)
    assert KickerParams().ball_speed(0) == 0.0
    timing = TimingParams()
    assert timing.substeps_per_tick == 10 and timing.substep_s == 0.002
    robot = RobotParams()
    assert robot.front_width > robot.mouth_width
    assert 2 * robot.radius > 0.18  # bigger than the SSL limit, as the paper says
