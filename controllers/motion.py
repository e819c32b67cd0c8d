"""The Position Control task (Sec. 3, Fig. 6): three world-frame PIDs -> wheel set points."""

import math
from typing import Final

from mypy_extensions import mypyc_attr

from controllers.config import Limits
from controllers.kinematics import (
    HALF_SQRT3,
    limit_planar_speed,
    limit_wheel_speeds,
    wrap_angle,
)
from controllers.pid import Pid, PidGains

# math functions without a mypyc primitive, bound once: compiled, math.<name>(...) looks
# the name up in the module at every call, a third of the call's cost.
_hypot: Final = math.hypot


@mypyc_attr(serializable=True)  # pickles without calling __init__
class PositionController:
    """x, y and heading loops on the fused pose; their outputs are a world-frame velocity,
    turned into robot-frame velocity (Eq. 4) and then wheel set points (Eq. 2).

    Limits keep direction: the translational velocity is shortened as a vector, and when a
    wheel set point exceeds its limit all three are scaled by the same factor. The velocity
    command is also shaped: it grows by at most ``max_acceleration`` per second, so the
    wheels are not asked for more than their grip, and it never exceeds the braking curve
    sqrt(2*max_deceleration*distance); likewise for the heading.
    """

    __slots__ = ("x_pid", "y_pid", "theta_pid", "_wheel_base", "vx", "vy", "omega",
                 "_max_speed", "_max_wheel", "_max_spin", "_accel", "_decel", "_alpha",
                 "_alpha_decel")

    def __init__(self, x: PidGains, y: PidGains, theta: PidGains, limits: Limits,
                 wheel_base: float) -> None:
        self.x_pid = Pid(x)
        self.y_pid = Pid(y)
        self.theta_pid = Pid(theta, angular=True)  # error wrapped to +-pi: turn the short way
        self._wheel_base = wheel_base
        self.vx = self.vy = self.omega = 0.0  # last world-frame velocity command
        # Copied into slots: this runs every period.
        self._max_speed = limits.max_speed
        self._max_wheel = limits.max_wheel_speed
        self._max_spin = limits.max_spin
        self._accel = limits.max_acceleration
        self._decel = limits.max_deceleration
        self._alpha = limits.max_angular_acceleration
        self._alpha_decel = limits.max_angular_deceleration

    def reset(self) -> None:
        """Forget the three loops' state (after a wheel step test moved the robot)."""
        self.x_pid.reset()
        self.y_pid.reset()
        self.theta_pid.reset()
        self.vx = self.vy = self.omega = 0.0

    def pose_jumped(self, dx: float, dy: float, dtheta: float) -> None:
        """The fused pose jumped by a vision correction: no derivative kick from it."""
        self.x_pid.shift_measurement(dx)
        self.y_pid.shift_measurement(dy)
        self.theta_pid.shift_measurement(dtheta)

    def update(self, target_x: float, target_y: float, target_theta: float,
               x: float, y: float, theta: float, dt: float) -> tuple[float, float, float]:
        """One period: fused pose and target (m, m, rad) -> wheel set points (m/s)."""
        # Speed cap: the robot's limit, and the braking curve v = sqrt(2*a*d) that stops it
        # on the target.
        cap = math.sqrt(2.0 * self._decel * _hypot(target_x - x, target_y - y))
        if cap > self._max_speed:
            cap = self._max_speed
        vx, vy = limit_planar_speed(self.x_pid.update(target_x, x, dt),
                                    self.y_pid.update(target_y, y, dt), cap)
        # Slew: relative to the last command, braking (the part of the change against it)
        # may take max_deceleration, everything else (speeding up, turning) max_acceleration.
        vx, vy = _slew(self.vx, self.vy, vx, vy, self._accel * dt, self._decel * dt)
        omega = self.theta_pid.update(target_theta, theta, dt)
        spin_cap = math.sqrt(2.0 * self._alpha_decel * abs(wrap_angle(target_theta - theta)))
        if spin_cap > self._max_spin:
            spin_cap = self._max_spin
        if omega > spin_cap:
            omega = spin_cap
        elif omega < -spin_cap:
            omega = -spin_cap
        # Slew, as for the translation: braking by max_angular_deceleration, else by
        # max_angular_acceleration per second.
        last = self.omega
        change = omega - last
        most = (self._alpha_decel if change * last < 0.0 else self._alpha) * dt
        if change > most:
            omega = last + most
        elif change < -most:
            omega = last - most
        self.vx = vx
        self.vy = vy
        self.omega = omega
        # Eq. 4 then Eq. 2, written out: this is the hottest arithmetic in the firmware.
        c = math.cos(theta)
        s = math.sin(theta)
        vf = c * vx + s * vy
        half_vn = 0.5 * (c * vy - s * vx)
        spin = self._wheel_base * omega
        v1 = HALF_SQRT3 * vf + half_vn + spin
        v2 = -HALF_SQRT3 * vf + half_vn + spin
        v3 = spin - 2.0 * half_vn
        return limit_wheel_speeds(v1, v2, v3, self._max_wheel)


def _slew(old_x: float, old_y: float, new_x: float, new_y: float, speed_up: float,
          brake: float) -> tuple[float, float]:
    """Move the command from old toward new: the change's component against the old
    command (braking) by at most ``brake``, the rest (speeding up, turning) by at most
    ``speed_up``."""
    dx = new_x - old_x
    dy = new_y - old_y
    speed = _hypot(old_x, old_y)
    if speed > 0.0:
        ux = old_x / speed
        uy = old_y / speed
        along = dx * ux + dy * uy
    else:
        ux = uy = along = 0.0
    if along < 0.0:  # braking, and whatever turning comes with it
        against = max(along, -brake)
        px = dx - along * ux
        py = dy - along * uy
    else:
        against = 0.0
        px = dx
        py = dy
    rest = _hypot(px, py)
    if rest > speed_up:
        px *= speed_up / rest
        py *= speed_up / rest
    return old_x + against * ux + px, old_y + against * uy + py
