"""Physical parameters of the field, the ball and the U-bot, in SI units.

The paper gives no sizes, so most numbers here are our choices for a cheap
omni-wheel robot somewhat larger than the SSL's 180 mm limit, started from the
public figures for such parts (docs/design.md) and later calibrated so that the closed loop
reproduces the paper's Section 4. Every constant says its unit and where it
came from. All classes are frozen; derive changed copies with
:func:`controllers.param_checks.override`, which fails on names that do not exist, and
any impossible value fails at construction naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from dataclasses import field as dc_field

import numpy as np

from controllers.param_checks import (
    require,
    require_int,
    require_non_negative,
    require_positive,
    require_range,
)
from teamserver.field import FieldLayout
from ubot_env.kicker import KICKER_DRIVERS, KickerDriver, SolenoidParams, speed_table
from ubot_env.manufacturing import ManufacturingTolerances, RobotBuild, combined

GRAVITY = 9.81  # m/s²; standard gravity

# The paper's wheel layout (Eq. 1/2 as docs/design.md corrects them): wheel 1 front right at
# −60°, wheel 2 front left at +60°, wheel 3 rear at 180°, robot frame, x forward.
WHEEL_ANGLES = (math.radians(-60.0), math.radians(60.0), math.radians(180.0))  # rad


@dataclass(frozen=True)
class FieldParams(FieldLayout):
    """The field as the simulator builds it: the lines a team server knows
    (:class:`~teamserver.field.FieldLayout`, SSL 2013) and the walls' physics."""

    wall_thickness: float = 0.10  # m; ours: collision walls this thick cannot be skipped by an
    #                               8 m/s ball in a 2 ms substep (16 mm of travel)
    wall_elasticity: float = 0.8  # 1; pymunk multiplies shape elasticities: ball→wall e ≈ 0.64
    goal_elasticity: float = 0.1  # 1; SSL goals line their inner walls with damping foam
    wall_friction: float = 0.4  # 1; pymunk multiplies frictions

    def __post_init__(self) -> None:
        super().__post_init__()
        require_positive(self, "wall_thickness")
        require_non_negative(self, "wall_friction")
        require_range(self, "wall_elasticity", 0.0, 1.0)
        require_range(self, "goal_elasticity", 0.0, 1.0)


@dataclass(frozen=True)
class BallParams:
    """The SSL ball: an orange golf ball."""

    radius: float = 0.0215  # m; 43 mm golf ball, SSL rules
    mass: float = 0.046  # kg; 46 g golf ball, SSL rules
    rolling_deceleration: float = 0.4  # m/s²; ER-Force sim ≈ 0.35, grSim ≈ 0.5 (docs/design.md)
    elasticity: float = 0.8  # 1; with the walls' 0.8 → e ≈ 0.64, with robots' 0.6 → e ≈ 0.48
    friction: float = 0.2  # 1; low: a golf ball slides along plastic skirts
    spin_decay_time: float = 0.1  # s; ours: 2-D spin picked up in contacts dies out quickly

    def __post_init__(self) -> None:
        require_positive(self, "radius", "mass", "spin_decay_time")
        require_non_negative(self, "rolling_deceleration", "friction")
        require_range(self, "elasticity", 0.0, 1.0)

    @property
    def inertia(self) -> float:
        """Solid sphere, kg·m² (a golf ball is close to uniform)."""
        return 0.4 * self.mass * self.radius**2


@dataclass(frozen=True)
class BatteryParams:
    """The robot's 3S LiPo pack: an open-circuit voltage behind an internal resistance.

    All three drives draw from it, so a hard start of three motors sags the voltage each of
    them sees (``ubot_env.drivetrain``).
    """

    voltage: float = 12.3  # V, open circuit; ours: a charged 3S pack (4.1 V per cell), as
    #                        teams start a test or a match; 11.1 V nominal, 12.6 V full
    internal_resistance: float = 0.10  # Ω, pack plus leads, switch and connectors; ours: three
    #                                    small cells at ≈ 15 mΩ (a few to 20 mΩ per cell for
    #                                    such packs) and ≈ 55 mΩ of wiring
    electronics_current: float = 0.15  # A; ours: 72 MHz MCU, Bluetooth module, encoders

    def __post_init__(self) -> None:
        require_positive(self, "voltage")
        require_non_negative(self, "internal_resistance", "electronics_current")


@dataclass(frozen=True)
class DriverParams:
    """The H-bridge of one motor: MOSFETs with on-resistance, and a current limit.

    Sign-magnitude PWM with brake-mode decay: duty 0 shorts the motor, duty u applies
    u times the battery's voltage; the battery supplies u times the motor current.
    """

    on_resistance: float = 0.57  # Ω, high plus low side; datasheet class of a cheap
    #                              current-regulating MOSFET bridge (DRV8871: 565 mΩ typ.)
    current_limit: float = 0.85  # A; the bridge's cycle-by-cycle current regulation, set by
    #                             one resistor. Calibrated: with it the robot accelerates at
    #                             about half the top SSL robots' rate, the paper's figure
    #                             (docs/calibration.md); the motor itself stalls at 5.5 A.

    def __post_init__(self) -> None:
        require_non_negative(self, "on_resistance")
        require_positive(self, "current_limit")


@dataclass(frozen=True)
class MotorParams:
    """A geared brushed DC motor with quadrature encoder, US$40 class (paper Sec. 3).

    The Pololu 37D 18.75:1 gearmotor with a 64 CPR encoder (docs/design.md, "The robot's
    figures"), from its product page and datasheet: 530-540 RPM and 0.15-0.2 A free-run,
    5.5 A and 8.5 kg·cm stall, all at 12 V.
    """

    resistance: float = 2.2  # Ω, armature; 12 V / 5.5 A stall (Pololu 37D datasheet)
    ke: float = 0.0109  # V·s/rad at the motor shaft; (12 V − 0.2 A·2.2 Ω) / 540 RPM·18.75
    kt: float = 0.0109  # N·m/A at the motor shaft (= Ke in SI)
    gear_ratio: float = 18.75  # 1; motor turns per wheel turn (Pololu 37D "19:1")
    gear_efficiency: float = 0.77  # 1; 8.5 kg·cm stall = 0.77 · 18.75 · Kt · (5.5 − 0.2 A)
    backlash: float = math.radians(1.5)  # rad at the output shaft; ours: cheap spur gearbox 1–3°
    rotor_inertia: float = 1.0e-6  # kg·m²; ours: a 37 mm can motor's rotor
    # The 0.2 A free-run current is 2.2 mN·m of friction at 1060 rad/s: part dry (brushes,
    # bearings, gear mesh), part viscous (ours: 2/3 dry).
    coulomb_friction: float = 1.5e-3  # N·m at the motor shaft
    stiction: float = 2.0e-3  # N·m at the motor shaft; ours: breakaway ≈ 1.3× the dry friction
    viscous_friction: float = 6.4e-7  # N·m·s/rad at the motor shaft; the other 0.7 mN·m
    encoder_cpr: int = 64  # counts per motor-shaft turn (16 lines × 4 edges), Pololu 37D

    def __post_init__(self) -> None:
        require_positive(self, "resistance", "ke", "kt", "gear_ratio", "rotor_inertia")
        require_non_negative(self, "backlash", "viscous_friction", "coulomb_friction",
                             "stiction")
        require_range(self, "gear_efficiency", 0.05, 1.0)
        require(self, "stiction", self.stiction >= self.coulomb_friction,
                "must be at least coulomb_friction")
        require_int(self, "encoder_cpr", 1)

    @property
    def counts_per_wheel_rev(self) -> float:
        """Encoder counts per wheel turn (1200 for the defaults)."""
        return self.encoder_cpr * self.gear_ratio

    def no_load_speed(self, voltage: float = 12.0) -> float:
        """Output-shaft speed with no load at ``voltage`` (V) on the terminals, rad/s: where
        the motor's torque just meets its own friction."""
        ke, kt, r = self.ke, self.kt, self.resistance
        # V = i·R + Ke·ω and Kt·i = Tc + b·ω, at the motor shaft.
        omega = (voltage - r * self.coulomb_friction / kt) / (ke + r * self.viscous_friction / kt)
        return max(omega, 0.0) / self.gear_ratio

    def stall_torque(self, voltage: float = 12.0, current_limit: float = math.inf) -> float:
        """Output-shaft torque at stall (V on the terminals, current within the limit), N·m."""
        current = min(voltage / self.resistance, current_limit)
        return self.gear_ratio * (self.gear_efficiency * self.kt * current
                                  - self.coulomb_friction)


@dataclass(frozen=True)
class WheelParams:
    """An omni wheel: a driven rim with two staggered rows of free rollers across it."""

    radius: float = 0.030  # m; ours: 60 mm double-row omni wheel, a common cheap size
    inertia: float = 1.5e-5  # kg·m²; ours: ≈ 40 g wheel, radius of gyration ≈ 20 mm
    traction_friction: float = 0.8  # 1; ours: rubber rollers on carpet, 0.6–1.0: above the
    #                                 drive's braking force (current limit plus gearbox
    #                                 friction), so wheels creep rather than skid
    slip_damping: float = 300.0  # N/(m/s); ours: tyre creep; ≈ 17 mm/s of creep at full traction,
    #                              and c·dt/m_eff < 1 keeps the 2 ms explicit coupling smooth
    rolling_resistance: float = 0.02  # 1; ours: rolling-resistance coefficient of a small
    #                                   omni wheel on carpet (its rollers sink into the pile)
    roller_resistance: float = 0.02  # 1; ours: the same for the free rollers, rolling sideways
    roller_damping: float = 0.2  # N/(m/s); ours: bearing drag of the free rollers, sideways
    row_offset: float = 0.005  # m; ours: half the spacing of a double-row wheel's roller rows.
    #                            The contact alternates between the rows, moving along the
    #                            axle: each wheel's distance to the centre varies by ± this
    rollers_per_row: int = 5  # ours: five rollers in each of the two rows

    def __post_init__(self) -> None:
        require_positive(self, "radius", "inertia", "slip_damping")
        require_non_negative(self, "traction_friction", "roller_damping", "rolling_resistance",
                             "roller_resistance", "row_offset")
        require_int(self, "rollers_per_row", 1, 100)


@dataclass(frozen=True)
class KickerParams:
    """A flat solenoid kicker with a 25 mm plunger (paper Sec. 3), on one of two drivers.

    The ball's speed for each force level is not a table: ``ubot_env.kicker`` integrates the
    driver's source (the enhanced driver's capacitor bank, or the 2015 driver's battery),
    the coil's current and the plunger's push over its stroke. The solenoid is calibrated
    once so that the enhanced driver's level 9 gives the paper's 2.8 m/s; the 2015 driver's
    1.4 m/s follows from its own hardware (``ubot_env.kicker.KICKER_DRIVERS``).
    """

    profile: str = "enhanced"  # the driver: a key of ubot_env.kicker.KICKER_DRIVERS
    levels: int = 9  # force levels 1..9; the command packet's force digit (docs/design.md)
    reach: float = 0.025  # m; plunger travel, paper Sec. 3
    solenoid: SolenoidParams = dc_field(default_factory=SolenoidParams)

    def __post_init__(self) -> None:
        require(self, "profile", self.profile in KICKER_DRIVERS,
                f"must be one of {sorted(KICKER_DRIVERS)}")
        require_int(self, "levels", 1, 9)
        require_positive(self, "reach")
        require(self, "solenoid", isinstance(self.solenoid, SolenoidParams),
                "must be a SolenoidParams")

    @property
    def driver(self) -> KickerDriver:
        return KICKER_DRIVERS[self.profile]

    @property
    def recharge_time(self) -> float:
        """Shortest time between kicks, s: the bank's recharge from empty (enhanced), or the
        firmware's refire interval (2015)."""
        return self.driver.refire_interval

    def ball_speeds(self, battery: BatteryParams, ball_mass: float = 0.046) -> tuple[float, ...]:
        """Ball speed (m/s) for each level 0..levels, from the kicker model (cached)."""
        return speed_table(self.solenoid, self.driver, self.levels, ball_mass,
                           battery.voltage, battery.internal_resistance)

    def ball_speed(self, level: int, battery: BatteryParams | None = None,
                   ball_mass: float = 0.046) -> float:
        """Ball speed for a force level, m/s (0 for level 0; levels above the top clip)."""
        speeds = self.ball_speeds(battery if battery is not None else BatteryParams(),
                                  ball_mass)
        return speeds[max(0, min(level, self.levels))]


@dataclass(frozen=True)
class DribblerParams:
    """A backspin roller across the mouth (paper Sec. 3): holds a touching ball while it spins."""

    grip_force: float = 0.3  # N at full speed; ours: holds the 46 g ball up to ≈ 6 m/s²
    stiffness: float = 60.0  # N/m; ours: ball-to-roller spring, ≈ 5.7 Hz with the ball
    damping: float = 3.3  # N·s/m; ours: ≈ critical for the 46 g ball
    capture_gap: float = 0.01  # m; ours: the ball "touches the mouth" within this of the face

    def __post_init__(self) -> None:
        require_non_negative(self, "grip_force", "stiffness", "damping")
        require_positive(self, "capture_gap")


@dataclass(frozen=True)
class RobotParams:
    """One U-bot: body, three omni-wheel drives, kicker, dribbler and ball sensor."""

    radius: float = 0.11  # m; ours: larger than SSL's 90 mm (paper: "too big" for the SSL)
    front_offset: float = 0.08  # m; centre to the flat front (mouth 151 mm wide across)
    mass: float = 2.6  # kg; ours: 3 × 0.3 kg gearmotors, wheels, 3S pack, chassis, kicker
    inertia: float = 0.018  # kg·m²; ours: disc 0.5·m·r² = 0.0157, more mass at the rim
    wheel_base: float = 0.085  # m; R of Eq. 1/2, centre to each wheel's contact
    mouth_width: float = 0.08  # m; ours: dribbler roller and ball-sensor width
    ball_sensor_range: float = 0.012  # m; ours: IR break-beam just in front of the face
    elasticity: float = 0.6  # 1; ours: plastic skirt
    friction: float = 0.3  # 1; ours: plastic skirt
    motor: MotorParams = dc_field(default_factory=MotorParams)
    wheel: WheelParams = dc_field(default_factory=WheelParams)
    battery: BatteryParams = dc_field(default_factory=BatteryParams)
    driver: DriverParams = dc_field(default_factory=DriverParams)
    kicker: KickerParams = dc_field(default_factory=KickerParams)
    dribbler: DribblerParams = dc_field(default_factory=DribblerParams)
    # This robot's deviations from the design (exact by default), and the spread an Arena
    # draws each robot's deviations from at every reset (ubot_env.manufacturing).
    build: RobotBuild = dc_field(default_factory=RobotBuild)
    tolerances: ManufacturingTolerances = dc_field(default_factory=ManufacturingTolerances)

    def __post_init__(self) -> None:
        require_positive(
            self, "radius", "front_offset", "mass", "inertia", "wheel_base", "mouth_width",
            "ball_sensor_range",
        )
        require_range(self, "elasticity", 0.0, 1.0)
        require_non_negative(self, "friction")
        require(self, "front_offset", self.front_offset < self.radius,
                "must be inside the radius")
        require(self, "wheel_base", self.wheel_base < self.radius, "must be inside the radius")
        require(self, "mouth_width", self.mouth_width <= self.front_width,
                "must fit the flat front")
        for name, kind in (("build", RobotBuild), ("tolerances", ManufacturingTolerances)):
            require(self, name, isinstance(getattr(self, name), kind),
                    f"must be a {kind.__name__}")
        for k, w in enumerate(self.build.wheels):
            require(self, "build", self.wheel.radius + w.radius > 0.5 * self.wheel.radius,
                    f"wheel {k + 1}'s radius deviation is impossible")
            require(self, "build", 0.0 < self.wheel_base + w.mount_radius < self.radius,
                    f"wheel {k + 1} must sit inside the body")
        cx, cy = self.build.com_offset
        require(self, "build", math.hypot(cx, cy) < 0.5 * self.wheel_base,
                "centre of mass must lie well inside the wheels")

    @property
    def front_width(self) -> float:
        """Width of the flat front chord, m."""
        return 2.0 * math.sqrt(self.radius**2 - self.front_offset**2)

    @property
    def wheel_normal_load(self) -> float:
        """Weight on each wheel of a robot as designed, N (centre of mass at the centre)."""
        return self.mass * GRAVITY / 3.0

    def wheel_geometry(self) -> tuple[tuple[float, float, float, float], ...]:
        """Each wheel as built, robot frame: (contact x m, contact y m, drive direction rad,
        rolling radius m). As designed, wheel k sits at R·(cos α_k, sin α_k) and drives
        along the tangent α_k + 90° (docs/design.md, Kinematics)."""
        out = []
        for alpha, w in zip(WHEEL_ANGLES, self.build.wheels, strict=True):
            a = alpha + w.mount_angle
            r = self.wheel_base + w.mount_radius
            out.append((r * math.cos(a), r * math.sin(a), a + math.pi / 2 + w.axle_angle,
                        self.wheel.radius + w.radius))
        return tuple(out)

    def wheel_normal_loads(self) -> tuple[float, float, float]:
        """Weight on each wheel as built, N: the three contacts carry m·g with the moments
        balanced about the centre of mass (statics of a three-legged stool)."""
        geometry = self.wheel_geometry()
        cx, cy = self.build.com_offset
        a = np.array([[1.0, 1.0, 1.0], [g[0] for g in geometry], [g[1] for g in geometry]])
        weight = self.mass * GRAVITY
        loads = np.linalg.solve(a, np.array([weight, weight * cx, weight * cy]))
        return (float(loads[0]), float(loads[1]), float(loads[2]))

    def drawn(self, rng: np.random.Generator) -> RobotParams:
        """One robot built to this design: its build plus a fresh draw from its tolerances,
        which the result no longer carries (drawing it again changes nothing)."""
        if self.tolerances.zero:
            return self
        return replace(self, build=combined(self.build, self.tolerances.draw(rng)),
                       tolerances=ManufacturingTolerances.none())


@dataclass(frozen=True)
class TimingParams:
    """Integer timing, validated once: no float accumulators anywhere."""

    substep_ms: int = 2  # ms; physics substep
    tick_ms: int = 20  # ms; the firmware's main period (paper Sec. 3)
    solver_iterations: int = 10  # pymunk's iterations per substep
    collision_slop: float = 0.0005  # m; pymunk's default 0.1 assumes pixels
    max_ball_travel: float = 0.008  # m per physics step; ours: faster balls (over 4 m/s at
    #                                 2 ms) get the substep cut, so they sink at most this deep

    def __post_init__(self) -> None:
        require_int(self, "substep_ms", 1, 20)
        require_int(self, "tick_ms", 1)
        require(self, "substep_ms", self.tick_ms % self.substep_ms == 0,
                f"must divide tick_ms={self.tick_ms} exactly")
        require_int(self, "solver_iterations", 1, 100)
        require_positive(self, "collision_slop", "max_ball_travel")

    @property
    def substep_s(self) -> float:
        return self.substep_ms / 1000.0

    @property
    def substeps_per_tick(self) -> int:
        return self.tick_ms // self.substep_ms


@dataclass(frozen=True)
class WorldParams:
    """Everything but the robots: field, ball and timing."""

    field: FieldParams = dc_field(default_factory=FieldParams)
    ball: BallParams = dc_field(default_factory=BallParams)
    timing: TimingParams = dc_field(default_factory=TimingParams)
