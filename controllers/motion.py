"""The Position Control task (Sec. 3, Fig. 6): three world-frame PIDs -> wheel set points."""

from controllers.config import Limits
from controllers.kinematics import (
    limit_planar_speed,
    limit_wheel_speeds,
    wheel_speeds,
    world_to_robot,
)
from controllers.pid import Pid, PidGains


class PositionController:
    """x, y and heading loops on the fused pose; their outputs are a world-frame velocity,
    turned into robot-frame velocity (Eq. 4) and then wheel set points (Eq. 2).

    Limits keep direction: the translational velocity is shortened as a vector, and when a
    wheel set point exceeds its limit all three are scaled by the same factor.
    """

    __slots__ = ("x_pid", "y_pid", "theta_pid", "_limits", "_wheel_base", "vx", "vy", "omega")

    def __init__(self, x: PidGains, y: PidGains, theta: PidGains, limits: Limits,
                 wheel_base: float) -> None:
        self.x_pid = Pid(x)
        self.y_pid = Pid(y)
        self.theta_pid = Pid(theta, angular=True)  # error wrapped to +-pi: turn the short way
        self._limits = limits
        self._wheel_base = wheel_base
        self.vx = self.vy = self.omega = 0.0  # last world-frame velocity command

    def reset(self) -> None:
        """Forget the three loops' state (after a wheel step test moved the robot)."""
        self.x_pid.reset()
        self.y_pid.reset()
        self.theta_pid.reset()

    def pose_jumped(self, dx: float, dy: float, dtheta: float) -> None:
        """The fused pose jumped by a vision correction: no derivative kick from it."""
        self.x_pid.shift_measurement(dx)
        self.y_pid.shift_measurement(dy)
        self.theta_pid.shift_measurement(dtheta)

    def update(self, target_x: float, target_y: float, target_theta: float,
               x: float, y: float, theta: float, dt: float) -> tuple[float, float, float]:
        """One period: fused pose and target (m, m, rad) -> wheel set points (m/s)."""
        limits = self._limits
        vx, vy = limit_planar_speed(self.x_pid.update(target_x, x, dt),
                                    self.y_pid.update(target_y, y, dt), limits.max_speed)
        omega = self.theta_pid.update(target_theta, theta, dt)
        if omega > limits.max_spin:
            omega = limits.max_spin
        elif omega < -limits.max_spin:
            omega = -limits.max_spin
        self.vx = vx
        self.vy = vy
        self.omega = omega
        vf, vn, omega = world_to_robot(vx, vy, omega, theta)
        v1, v2, v3 = wheel_speeds(vf, vn, omega, self._wheel_base)
        return limit_wheel_speeds(v1, v2, v3, limits.max_wheel_speed)
