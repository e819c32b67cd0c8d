"""Parameter dataclasses: impossible values fail at construction, naming the field."""

import math

import pytest

from controllers.param_checks import ParameterError, override
from ubot_env.manufacturing import ManufacturingTolerances, RobotBuild, WheelBuild
from ubot_env.params import (
    BallParams,
    BatteryParams,
    DribblerParams,
    DriverParams,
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
        (BatteryParams, "voltage", 0.0),
        (BatteryParams, "internal_resistance", -0.1),
        (DriverParams, "current_limit", 0.0),
        (DriverParams, "on_resistance", math.nan),
        (MotorParams, "stiction", 1e-4),  # below the Coulomb friction
        (WheelParams, "rollers_per_row", 0),
        (WheelBuild, "radius", math.inf),
        (WheelBuild, "motor_constant", -0.9),
        (ManufacturingTolerances, "axle_angle", -0.01),
        (ManufacturingTolerances, "motor_constant", 0.5),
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
    assert motor.counts_per_wheel_rev == pytest.approx(1200.0)  # docs/design.md: 64 CPR × 18.75
    # Pololu 37D 18.75:1 at 12 V: 530-540 RPM free-run, 8.5 kg·cm (0.83 N·m) stall.
    assert motor.no_load_speed(12.0) * 60 / (2 * math.pi) == pytest.approx(535, abs=6)
    assert motor.stall_torque(12.0) == pytest.approx(0.83, rel=0.02)
    # The kicker's speeds come from its model: level 9 calibrated to 2.8 m/s, the 2015
    # driver's 1.4 m/s from its own hardware.
    assert KickerParams().ball_speed(9) == pytest.approx(2.8, rel=0.02)
    assert KickerParams(profile="2015").ball_speed(9) == pytest.approx(1.4, rel=0.1)
    assert KickerParams().ball_speed(0) == 0.0
    speeds = KickerParams().ball_speeds(BatteryParams())
    assert all(a < b for a, b in zip(speeds, speeds[1:], strict=False))
    timing = TimingParams()
    assert timing.substeps_per_tick == 10 and timing.substep_s == 0.002
    robot = RobotParams()
    assert robot.front_width > robot.mouth_width
    assert 2 * robot.radius > 0.18  # bigger than the SSL limit, as the paper says


def test_as_built_geometry_and_loads():
    robot = RobotParams()
    # As designed: wheels at −60°, +60°, 180°, 85 mm out, driving along the tangent.
    for (x, y, drive, radius), alpha in zip(robot.wheel_geometry(), (-60, 60, 180),
                                            strict=True):
        assert math.hypot(x, y) == pytest.approx(robot.wheel_base)
        assert math.degrees(math.atan2(y, x)) == pytest.approx(alpha if alpha < 180 else 180)
        assert math.degrees(drive) == pytest.approx(alpha + 90)
        assert radius == robot.wheel.radius
    assert robot.wheel_normal_loads() == pytest.approx([robot.wheel_normal_load] * 3)
    # A centre of mass toward wheel 3 (the rear) loads it more; the loads still carry m·g.
    rear = override(robot, build=RobotBuild(com_offset=(-0.01, 0.0)))
    loads = rear.wheel_normal_loads()
    assert sum(loads) == pytest.approx(robot.mass * 9.81)
    assert loads[2] > loads[0] == pytest.approx(loads[1])
    with pytest.raises(ParameterError, match="RobotParams.build"):
        override(robot, build=RobotBuild(com_offset=(0.05, 0.0)))


def test_drawn_robots_scatter_by_seed_and_keep_no_tolerance():
    import numpy as np

    design = RobotParams()
    a = design.drawn(np.random.default_rng(1))
    b = design.drawn(np.random.default_rng(1))
    c = design.drawn(np.random.default_rng(2))
    assert a == b and a != c and not a.build.exact
    assert a.tolerances.zero and a.drawn(np.random.default_rng(3)) == a
    exact = override(design, tolerances=ManufacturingTolerances.none())
    assert exact.drawn(np.random.default_rng(1)) is exact
