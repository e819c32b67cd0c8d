"""How one U-bot as built differs from the design, and the tolerances such robots are built to.

No two cheap robots are alike. The firmware dead-reckons with the design's geometry (58 mm
wheels 85 mm from the centre at −60°, +60° and 180°), but each real robot's wheels are a
little bigger or smaller, their brackets a little off, their motors a little stronger or
weaker, and its battery and kicker shift the centre of mass. Those differences are what
make odometry drift for physical reasons (the paper: "limitations of the sensors, gearbox
backlash and slight wheel slip during hard accelerations"), and they are drawn here:

* :class:`WheelBuild`, :class:`RobotBuild`: one robot's deviations from the design, in SI
  units. ``RobotBuild()`` is a robot exactly as designed.
* :class:`ManufacturingTolerances`: the spread (one standard deviation) of each deviation
  across robots, with where each figure comes from; :meth:`ManufacturingTolerances.draw`
  builds one robot from a seeded generator. ``ManufacturingTolerances.none()`` draws
  robots exactly as designed, and so does a robot whose tolerances are all zero.

``RobotParams.build`` holds a robot's deviations and ``RobotParams.tolerances`` the spread
an ``Arena`` draws a fresh robot from at every ``reset`` (see ``RobotParams.as_built``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from controllers.param_checks import ParameterError, require, require_finite, require_non_negative


@dataclass(frozen=True)
class WheelBuild:
    """One drive as built: deviations from the design, SI units (0 = as designed)."""

    radius: float = 0.0  # m; rolling radius, added to WheelParams.radius
    mount_radius: float = 0.0  # m; contact's distance from the centre, added to wheel_base
    mount_angle: float = 0.0  # rad; where the wheel sits around the centre, added to −60/60/180°
    axle_angle: float = 0.0  # rad; the drive direction's misalignment from the tangent
    motor_constant: float = 0.0  # 1; relative change of the motor's Ke = Kt
    motor_resistance: float = 0.0  # 1; relative change of the armature resistance

    def __post_init__(self) -> None:
        require_finite(self, *(f.name for f in fields(self)))
        require(self, "motor_constant", self.motor_constant > -0.5, "must be > -0.5")
        require(self, "motor_resistance", self.motor_resistance > -0.5, "must be > -0.5")


_EXACT_WHEELS = (WheelBuild(), WheelBuild(), WheelBuild())


@dataclass(frozen=True)
class RobotBuild:
    """One robot as built: its three drives (wheel 1, 2, 3) and its centre of mass."""

    wheels: tuple[WheelBuild, WheelBuild, WheelBuild] = _EXACT_WHEELS
    com_offset: tuple[float, float] = (0.0, 0.0)  # m; centre of mass from the centre, robot frame

    def __post_init__(self) -> None:
        if (not isinstance(self.wheels, tuple) or len(self.wheels) != 3
                or not all(isinstance(w, WheelBuild) for w in self.wheels)):
            raise ParameterError(f"RobotBuild.wheels must be a tuple of 3 WheelBuild "
                                 f"(got {self.wheels!r})")
        offset = self.com_offset
        if (not isinstance(offset, tuple) or len(offset) != 2
                or not all(isinstance(v, int | float) and math.isfinite(v) for v in offset)):
            raise ParameterError(f"RobotBuild.com_offset must be a tuple of 2 finite numbers "
                                 f"(got {offset!r})")

    @property
    def exact(self) -> bool:
        """Whether this robot is exactly as designed."""
        return self == RobotBuild()


@dataclass(frozen=True)
class ManufacturingTolerances:
    """One standard deviation of each as-built deviation, across robots (normal draws).

    The paper gives none. The figures are what a hand-assembled robot of catalogue parts
    holds; the odometry-related ones were then calibrated (docs/calibration.md) so that
    dead reckoning alone drifts as the paper's robot did: up to about 100 mm in 10 s of
    aggressive driving.
    """

    # The four odometry-relevant ones are one set of ratios times a calibrated scale
    # (ubot_env.paper_calibration, docs/calibration.md).
    wheel_radius: float = 0.029e-3  # m; moulded omni wheels with rubber rollers
    mount_radius: float = 0.144e-3  # m; brackets on a laser-cut plate
    mount_angle: float = math.radians(0.072)  # rad; bracket holes on a laser-cut plate
    axle_angle: float = math.radians(0.072)  # rad; a motor clamped in its bracket
    motor_constant: float = 0.04  # 1; ours: cheap brushed motors' torque constants
    #                                scatter by several percent from unit to unit
    motor_resistance: float = 0.05  # 1; ours: winding and brush resistance scatter
    com_offset: float = 3.0e-3  # m per axis; ours: battery, kicker capacitor and wiring
    #                             placed by hand

    def __post_init__(self) -> None:
        require_non_negative(self, *(f.name for f in fields(self)))
        require(self, "motor_constant", self.motor_constant < 0.15, "must be < 0.15")
        require(self, "motor_resistance", self.motor_resistance < 0.15, "must be < 0.15")

    @classmethod
    def none(cls) -> ManufacturingTolerances:
        """No spread: every robot drawn is exactly as designed (or as its build says)."""
        return cls(**{f.name: 0.0 for f in fields(cls)})

    @property
    def zero(self) -> bool:
        return all(getattr(self, f.name) == 0.0 for f in fields(self))

    def draw(self, rng: np.random.Generator) -> RobotBuild:
        """One robot, drawn from ``rng`` (always 20 normal draws, so streams stay aligned)."""
        z = rng.standard_normal(20)
        wheels = tuple(
            WheelBuild(
                radius=float(self.wheel_radius * z[6 * k]),
                mount_radius=float(self.mount_radius * z[6 * k + 1]),
                mount_angle=float(self.mount_angle * z[6 * k + 2]),
                axle_angle=float(self.axle_angle * z[6 * k + 3]),
                motor_constant=self.motor_constant * _clip3(z[6 * k + 4]),
                motor_resistance=self.motor_resistance * _clip3(z[6 * k + 5]),
            ) for k in range(3))
        return RobotBuild(wheels=wheels,  # type: ignore[arg-type]
                          com_offset=(float(self.com_offset * z[18]),
                                      float(self.com_offset * z[19])))


def _clip3(z: float) -> float:
    """A normal draw cut at three standard deviations (a motor that far off is rejected)."""
    return float(min(max(z, -3.0), 3.0))


def combined(base: RobotBuild, drawn: RobotBuild) -> RobotBuild:
    """``base``'s deviations plus ``drawn``'s (a known robot with fresh scatter on top)."""
    if drawn.exact:
        return base
    if base.exact:
        return drawn
    wheels = tuple(
        WheelBuild(**{f.name: getattr(a, f.name) + getattr(b, f.name) for f in fields(a)})
        for a, b in zip(base.wheels, drawn.wheels, strict=True))
    return RobotBuild(wheels=wheels,  # type: ignore[arg-type]
                      com_offset=(base.com_offset[0] + drawn.com_offset[0],
                                  base.com_offset[1] + drawn.com_offset[1]))


