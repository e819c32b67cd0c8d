"""Physical parameters of the field, the ball and the U-bot, in SI units.

The paper gives no sizes, so most numbers here are our choices for a cheap
omni-wheel robot somewhat larger than the SSL's 180 mm limit, started from the
public figures in the brief and later calibrated so that the closed loop
reproduces the paper's Section 4. Every constant says its unit and where it
came from. All classes are frozen; derive changed copies with
:func:`ubot_env.config.override`, which fails on names that do not exist, and
any impossible value fails at construction naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as dc_field

from ubot_env.config import (
    require,
    require_int,
    require_non_negative,
    require_positive,
    require_range,
)

GRAVITY = 9.81  # m/s²; standard gravity

# The paper's wheel layout (brief's corrected Eq. 1/2): wheel 1 front right at
# −60°, wheel 2 front left at +60°, wheel 3 rear at 180°, robot frame, x forward.
WHEEL_ANGLES = (math.radians(-60.0), math.radians(60.0), math.radians(180.0))  # rad


@dataclass(frozen=True)
class FieldParams:
    """The SSL 2013 single-size field (SSL rules 2013; as in ssl-sim's FIELD_2014_SINGLE).

    World frame: origin at the centre spot, x along the length, y across, both
    goals on the x axis. Walls enclose the playing area, the boundary and the
    referee walking area; each goal is a box behind its goal line.
    """

    length: float = 6.05  # m; playing area between goal lines, SSL 2013
    width: float = 4.05  # m; playing area between touch lines, SSL 2013
    boundary_width: float = 0.25  # m; run-off between the field lines and the boundary, SSL 2013
    referee_width: float = 0.425  # m; referee walking area inside the walls, SSL 2013
    goal_width: float = 0.70  # m; inner width between the posts, SSL 2013
    goal_depth: float = 0.18  # m; inner depth from goal line to the back wall, SSL 2013
    goal_wall_thickness: float = 0.02  # m; goal side and back walls, SSL 2013
    centre_circle_radius: float = 0.50  # m; SSL 2013
    wall_thickness: float = 0.10  # m; ours: collision walls this thick cannot be skipped by an
    #                               8 m/s ball in a 2 ms substep (16 mm of travel)
    wall_elasticity: float = 0.8  # 1; pymunk multiplies shape elasticities: ball→wall e ≈ 0.64
    goal_elasticity: float = 0.1  # 1; SSL goals line their inner walls with damping foam
    wall_friction: float = 0.4  # 1; pymunk multiplies frictions

    def __post_init__(self) -> None:
        require_positive(
            self, "length", "width", "goal_width", "goal_depth", "goal_wall_thickness",
            "wall_thickness", "centre_circle_radius",
        )
        require_non_negative(self, "boundary_width", "referee_width", "wall_friction")
        require_range(self, "wall_elasticity", 0.0, 1.0)
        require_range(self, "goal_elasticity", 0.0, 1.0)
        require(self, "goal_width", self.goal_width < self.width, "must be narrower than the field")
        require(
            self, "goal_depth", self.goal_depth + self.goal_wall_thickness
            <= self.boundary_width + self.referee_width,
            "plus the goal wall must fit between the goal line and the wall",
        )

    @property
    def half_length(self) -> float:
        return self.length / 2

    @property
    def half_width(self) -> float:
        return self.width / 2

    @property
    def wall_half_length(self) -> float:
        """Distance from the centre to the inner face of the end walls, m."""
        return self.half_length + self.boundary_width + self.referee_width

    @property
    def wall_half_width(self) -> float:
        """Distance from the centre to the inner face of the side walls, m."""
        return self.half_width + self.boundary_width + self.referee_width


@dataclass(frozen=True)
class BallParams:
    """The SSL ball: an orange golf ball."""

    radius: float = 0.0215  # m; 43 mm golf ball, SSL rules
    mass: float = 0.046  # kg; 46 g golf ball, SSL rules
    rolling_deceleration: float = 0.4  # m/s²; ER-Force sim ≈ 0.35, grSim ≈ 0.5 (brief)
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
class MotorParams:
    """A geared brushed DC motor with quadrature encoder, US$40 class (paper Sec. 3).

    Figures start from the brief's 37 mm gearmotor (18.75:1, 64 CPR on the
    motor shaft, R ≈ 2.2 Ω, Ke ≈ Kt ≈ 0.01 V·s/rad at 12 V).
    """

    battery_voltage: float = 12.0  # V; brief (3S LiPo, near full charge)
    resistance: float = 2.2  # Ω; armature, brief
    ke: float = 0.01  # V·s/rad; back-EMF constant at the motor shaft, brief
    kt: float = 0.01  # N·m/A; torque constant at the motor shaft, brief (= Ke in SI)
    gear_ratio: float = 18.75  # 1; motor turns per wheel turn, brief
    gear_efficiency: float = 0.8  # 1; ours: three spur stages at ≈ 0.93 each
    backlash: float = math.radians(1.5)  # rad at the output shaft; ours: cheap spur gearbox 1–3°
    rotor_inertia: float = 1.0e-6  # kg·m²; ours: 370-size can motor rotor
    viscous_friction: float = 2.0e-6  # N·m·s/rad at the motor shaft; ours, from ≈ 0.2 A no-load
    #                                   current at ≈ 1150 rad/s
    current_limit: float = 5.0  # A; ours: cheap H-bridge limit, just under the 5.5 A stall current
    encoder_cpr: int = 64  # counts per motor-shaft turn (16 lines × 4 edges), brief

    def __post_init__(self) -> None:
        require_positive(
            self, "battery_voltage", "resistance", "ke", "kt", "gear_ratio", "rotor_inertia",
            "current_limit",
        )
        require_non_negative(self, "backlash", "viscous_friction")
        require_range(self, "gear_efficiency", 0.05, 1.0)
        require_int(self, "encoder_cpr", 1)

    @property
    def counts_per_wheel_rev(self) -> float:
        """Encoder counts per wheel turn (1200 for the defaults)."""
        return self.encoder_cpr * self.gear_ratio

    @property
    def no_load_speed(self) -> float:
        """Output-shaft speed at full duty with no load, rad/s (friction ignored)."""
        return self.battery_voltage / (self.ke * self.gear_ratio)

    @property
    def stall_torque(self) -> float:
        """Output-shaft torque at stall, within the driver's current limit, N·m."""
        current = min(self.battery_voltage / self.resistance, self.current_limit)
        return self.gear_efficiency * self.gear_ratio * self.kt * current


@dataclass(frozen=True)
class WheelParams:
    """An omni wheel: a driven rim with free rollers across it."""

    radius: float = 0.029  # m; ours: 58 mm omni wheel, common cheap size
    inertia: float = 1.5e-5  # kg·m²; ours: ≈ 40 g wheel, radius of gyration ≈ 20 mm
    traction_friction: float = 0.8  # 1; ours: rubber rollers on carpet, 0.6–1.0
    slip_damping: float = 300.0  # N/(m/s); ours: tyre creep; ≈ 17 mm/s of creep at full traction,
    #                              and c·dt/m_eff < 1 keeps the 2 ms explicit coupling smooth
    roller_damping: float = 0.5  # N/(m/s); ours: bearing drag of the free rollers, sideways

    def __post_init__(self) -> None:
        require_positive(self, "radius", "inertia", "slip_damping")
        require_non_negative(self, "traction_friction", "roller_damping")


KICKER_PROFILES = {
    "enhanced": 2.8,  # m/s at full level; paper Sec. 4, the enhanced kicker driver
    "2015": 1.4,  # m/s at full level; paper Sec. 4, the RoboSprint 2015 driver
}


@dataclass(frozen=True)
class KickerParams:
    """A flat solenoid kicker with a 25 mm plunger (paper Sec. 3)."""

    profile: str = "enhanced"  # a key of KICKER_PROFILES
    levels: int = 9  # force levels 1..9; the command packet's force digit (brief)
    recharge_time: float = 0.5  # s; ours: the driver recharges its capacitor (ER-Force: 0.1 s)
    reach: float = 0.025  # m; plunger travel, paper Sec. 3

    def __post_init__(self) -> None:
        require(self, "profile", self.profile in KICKER_PROFILES,
                f"must be one of {sorted(KICKER_PROFILES)}")
        require_int(self, "levels", 1, 9)
        require_non_negative(self, "recharge_time")
        require_positive(self, "reach")

    @property
    def max_ball_speed(self) -> float:
        """Ball speed at the top level, m/s (paper Sec. 4)."""
        return KICKER_PROFILES[self.profile]

    def ball_speed(self, level: int) -> float:
        """Ball speed for a force level, m/s: linear in the level, 0 for level 0."""
        return self.max_ball_speed * max(0, min(level, self.levels)) / self.levels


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
    kicker: KickerParams = dc_field(default_factory=KickerParams)
    dribbler: DribblerParams = dc_field(default_factory=DribblerParams)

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

    @property
    def front_width(self) -> float:
        """Width of the flat front chord, m."""
        return 2.0 * math.sqrt(self.radius**2 - self.front_offset**2)

    @property
    def wheel_normal_load(self) -> float:
        """Weight on each wheel, N (centre of mass at the centre, no load transfer)."""
        return self.mass * GRAVITY / 3.0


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
