"""A fake U-bot behind the firmware's HAL: a small kinematic plant, for closed-loop tests.

Each wheel's rim speed follows its duty with a first-order lag; the body moves with the
wheels (optionally slipping, so dead reckoning drifts); encoders are 16-bit registers that
wrap. Geometry is written from the wheel angles, not from controllers.kinematics, so the
firmware's kinematics are checked against an independent derivation.
"""

import math

from controllers.config import FirmwareConfig
from controllers.firmware import Firmware

WHEEL_ANGLES = (math.radians(-60.0), math.radians(60.0), math.radians(180.0))
# Each wheel drives along (-sin a, cos a) in the robot frame.
DRIVE = tuple((-math.sin(a), math.cos(a)) for a in WHEEL_ANGLES)


class FakeRobot:
    """Implements controllers.hal.Hal."""

    def __init__(
        self,
        config: FirmwareConfig | None = None,
        *,
        pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
        start_ms: int = 0,
        encoder_start: tuple[int, int, int] = (65500, 40, 32760),
        top_speed: float = 1.78,  # m/s rim at duty 1
        time_constant: float = 0.07,  # s, wheel speed lag
        slip: tuple[float, float, float] = (0.0, 0.0, 0.0),  # ground speed = (1 - slip) * rim
    ) -> None:
        cfg = config or FirmwareConfig()
        self.metres_per_count = cfg.geometry.metres_per_count
        self.wheel_base = cfg.geometry.wheel_base
        self.top_speed = top_speed
        self.time_constant = time_constant
        self.slip = slip
        self.ms = start_ms
        self.x, self.y, self.theta = pose
        self.rim_speeds = [0.0, 0.0, 0.0]
        self.rim_travel = [0.0, 0.0, 0.0]
        self.encoder_start = encoder_start
        self.duties = (0.0, 0.0, 0.0)
        self.dribbler = 0.0
        self.kicks: list[tuple[int, int]] = []  # (ms, level)
        self.ball = False
        self.rx = bytearray()  # team server -> robot, not yet read
        self.tx = bytearray()  # robot -> team server
        self.write_sizes: list[int] = []  # bytes per link_write call
        self.history: dict[int, tuple[float, float, float]] = {self.ms: self.pose}

    # --- Hal ---
    def millis(self) -> int:
        return self.ms & 0xFFFFFFFF

    def read_encoders(self) -> tuple[int, int, int]:
        return tuple(  # type: ignore[return-value]
            (start + math.floor(travel / self.metres_per_count)) & 0xFFFF
            for start, travel in zip(self.encoder_start, self.rim_travel, strict=True)
        )

    def read_ball_sensor(self) -> bool:
        return self.ball

    def set_motor_duties(self, d1: float, d2: float, d3: float) -> None:
        for d in (d1, d2, d3):
            assert -1.0 <= d <= 1.0, d
        self.duties = (d1, d2, d3)

    def set_dribbler(self, duty: float) -> None:
        assert 0.0 <= duty <= 1.0
        self.dribbler = duty

    def fire_kicker(self, level: int) -> None:
        assert 1 <= level <= 9
        self.kicks.append((self.ms, level))

    def link_read(self) -> bytes:
        data = bytes(self.rx)
        self.rx.clear()
        return data

    def link_write(self, data: bytes) -> None:
        self.tx += data
        self.write_sizes.append(len(data))

    # --- the world ---
    def send(self, data: bytes) -> None:
        """Bytes from the team server arrive in the robot's receive buffer."""
        self.rx += data

    def take_tx(self) -> bytes:
        data = bytes(self.tx)
        self.tx.clear()
        return data

    def advance(self, ms: int) -> None:
        """Move the world on by ms, in 1 ms steps."""
        dt = 0.001
        lag = dt / self.time_constant
        for _ in range(ms):
            ground = []
            for i in range(3):
                v = self.rim_speeds[i]
                v += (self.top_speed * self.duties[i] - v) * lag
                self.rim_speeds[i] = v
                self.rim_travel[i] += v * dt
                ground.append(v * (1.0 - self.slip[i]))
            # Least-squares body twist of three wheels 120 deg apart (exact here).
            vf = sum(d[0] * g for d, g in zip(DRIVE, ground, strict=True)) * 2.0 / 3.0
            vn = sum(d[1] * g for d, g in zip(DRIVE, ground, strict=True)) * 2.0 / 3.0
            omega = sum(ground) / (3.0 * self.wheel_base)
            c, s = math.cos(self.theta), math.sin(self.theta)
            self.x += (c * vf - s * vn) * dt
            self.y += (s * vf + c * vn) * dt
            self.theta += omega * dt
            self.ms += 1
            self.history[self.ms] = self.pose

    @property
    def pose(self) -> tuple[float, float, float]:
        """The true pose, heading in [-pi, pi]."""
        return (self.x, self.y, math.remainder(self.theta, 2.0 * math.pi))

    def seen(self, delay_ms: int) -> tuple[float, float, float]:
        """What vision saw delay_ms ago (the start pose before the world began)."""
        return self.history.get(self.ms - delay_ms, self.history[min(self.history)])


def run(fw: Firmware, robot: FakeRobot, duration_ms: int) -> None:
    """Tick the firmware every tick_ms while the world moves on."""
    tick_ms = fw.config.timing.tick_ms
    for _ in range(duration_ms // tick_ms):
        fw.tick()
        robot.advance(tick_ms)
