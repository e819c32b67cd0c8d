"""Omni-wheel kinematics and frame transforms, the paper's Eq. 1-4 with the misprints fixed
(docs/design.md, "Kinematics").

Wheel 1 sits at -60 deg (front right), wheel 2 at +60 deg (front left), wheel 3 at 180 deg
(rear), angles in the robot frame with x forward. A wheel's speed is its rim speed (m/s)
along its drive direction (-sin a, cos a), so all three positive spin the robot CCW.
R is the distance from the robot's centre to a wheel's contact point.
"""

import math
from typing import Final

# math functions without a mypyc primitive, bound once: compiled, math.<name>(...) looks
# the name up in the module at every call, a third of the call's cost.
_remainder: Final = math.remainder

# Final: compiled, each is a C static rather than a dict lookup per use.
SQRT3: Final = math.sqrt(3.0)
HALF_SQRT3: Final = 0.5 * SQRT3
INV_SQRT3: Final = 1.0 / SQRT3
PI: Final = math.pi
TWO_PI: Final = 2.0 * math.pi


Vector3 = tuple[float, float, float]


def wheel_speeds(vf: float, vn: float, omega: float, wheel_base: float) -> Vector3:
    """Eq. 2: robot-frame velocity (m/s, m/s, rad/s) -> wheel rim speeds (m/s)."""
    spin = wheel_base * omega
    half_vn = 0.5 * vn
    return (HALF_SQRT3 * vf + half_vn + spin, -HALF_SQRT3 * vf + half_vn + spin, spin - vn)


def robot_velocity(v1: float, v2: float, v3: float, wheel_base: float) -> Vector3:
    """Eq. 1: wheel rim speeds (m/s) -> robot-frame velocity (vf m/s, vn m/s, omega rad/s).

    Also maps wheel displacements (m) to the robot-frame displacement (m, m, rad).
    """
    return ((v1 - v2) * INV_SQRT3, (v1 + v2 - 2.0 * v3) / 3.0, (v1 + v2 + v3) / (3.0 * wheel_base))


def robot_to_world(vf: float, vn: float, omega: float, theta: float) -> Vector3:
    """Eq. 3: robot-frame velocity -> world-frame velocity at heading theta (rad)."""
    c = math.cos(theta)
    s = math.sin(theta)
    return (c * vf - s * vn, s * vf + c * vn, omega)


def world_to_robot(vx: float, vy: float, omega: float, theta: float) -> Vector3:
    """Eq. 4: world-frame velocity -> robot-frame velocity at heading theta (rad)."""
    c = math.cos(theta)
    s = math.sin(theta)
    return (c * vx + s * vy, c * vy - s * vx, omega)


def wrap_angle(angle: float) -> float:
    """The same angle in [-pi, pi)."""
    if -PI <= angle < PI:  # the common case costs one comparison
        return angle
    wrapped = angle - TWO_PI * math.floor((angle + PI) / TWO_PI)
    if -PI <= wrapped < PI:
        return wrapped
    # Far from zero that subtraction cancels (8.1e15 rad came out as -4.0, and a status
    # packet then carried -229 degrees): the exact remainder instead, in [-pi, pi]
    exact = _remainder(angle, TWO_PI)
    return -PI if exact >= PI else exact


def limit_wheel_speeds(v1: float, v2: float, v3: float, limit: float) -> Vector3:
    """Scale all three set points by one factor so none exceeds limit (keeps the direction)."""
    # max(abs(v1), abs(v2), abs(v3)) as max does it (a later value replaces the peak only
    # if greater: a NaN stays where max would keep it), on unboxed floats once compiled.
    peak = abs(v1)
    a2 = abs(v2)
    if a2 > peak:
        peak = a2
    a3 = abs(v3)
    if a3 > peak:
        peak = a3
    if peak <= limit:
        return (v1, v2, v3)
    scale = limit / peak
    return (v1 * scale, v2 * scale, v3 * scale)


def limit_planar_speed(vx: float, vy: float, limit: float) -> tuple[float, float]:
    """Shorten (vx, vy) to at most limit, keeping its direction."""
    speed_sq = vx * vx + vy * vy
    if speed_sq <= limit * limit:
        return (vx, vy)
    scale = limit / math.sqrt(speed_sq)
    return (vx * scale, vy * scale)
