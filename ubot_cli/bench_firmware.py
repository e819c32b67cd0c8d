"""Time one robot's firmware: microseconds per 20 ms period (all eight tasks) and per tick.

A stand-in HAL turns duties into encoder counts and plays a team server sending one
command packet (target and a fresh vision frame) every period. The harness's own cost,
timed with a no-op in the firmware's place, is subtracted.

    python -m ubot_cli.bench_firmware [--periods 50000] [--repeats 5]
"""

import math
import time
from collections.abc import Callable

from controllers.config import FirmwareConfig
from controllers.firmware import Firmware
from controllers.packets import VALID_BALL, VALID_TARGET, VALID_VISION, CommandPacket
from controllers.packets import encode_command as encode
from ubot_cli import cli


class BenchHal:
    """The cheapest HAL that still closes the loop: counts advance with the duties."""

    def __init__(self, counts_per_period_at_full_duty: float) -> None:
        self.ms = 0
        self.counts = [0, 0, 0]
        self.duties = (0.0, 0.0, 0.0)
        self.rx = b""
        self.gain = counts_per_period_at_full_duty

    def millis(self) -> int:
        return self.ms

    def read_encoders(self) -> tuple[int, int, int]:
        c = self.counts
        return (c[0] & 0xFFFF, c[1] & 0xFFFF, c[2] & 0xFFFF)

    def read_ball_sensor(self) -> bool:
        return False

    def set_motor_duties(self, d1: float, d2: float, d3: float) -> None:
        self.duties = (d1, d2, d3)

    def set_dribbler(self, duty: float) -> None:
        pass

    def fire_kicker(self, level: int) -> None:
        pass

    def link_read(self) -> bytes:
        data, self.rx = self.rx, b""
        return data

    def link_write(self, data: bytes) -> None:
        pass

    def move(self) -> None:
        """One period of an ideal drive train (part of the harness, not timed)."""
        for i, duty in enumerate(self.duties):
            self.counts[i] += round(duty * self.gain)


def team_server_commands(count: int) -> list[bytes]:
    """A target that moves every second and a new vision frame, 35-95 ms old, each period."""
    packets = []
    for k in range(count):
        target = 0.5 * (k // 50 % 4)
        packets.append(encode(CommandPacket(
            target, -target, 0.3 * (k // 50 % 3), 0.001 * (k % 50), 0.0005 * k % 0.2,
            0.01 * (k % 7), (35 + k % 61) / 1000.0, 0, 0, 3,
            VALID_TARGET | VALID_VISION | VALID_BALL)))
    return packets


def timed(periods: int, step: Callable[[], None], hal: BenchHal, ticks: int, tick_ms: int,
          commands: list[bytes]) -> int:
    """Nanoseconds for periods of the harness calling step once per tick."""
    n = len(commands)
    start = time.perf_counter_ns()
    for k in range(periods):
        hal.rx = commands[k % n]
        for _ in range(ticks):
            hal.ms += tick_ms
            step()
        hal.move()
    return time.perf_counter_ns() - start


def main(argv: list[str] | None = None) -> None:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=cli.positive_int, default=50_000,
                        help="20 ms periods per run")
    parser.add_argument("--repeats", type=cli.positive_int, default=5,
                        help="runs; the best one counts")
    args = parser.parse_args(argv)

    config = FirmwareConfig()
    ticks = config.timing.period_ticks
    tick_ms = config.timing.tick_ms
    full_duty_counts = 1.78 * config.timing.period_s / config.geometry.metres_per_count
    commands = team_server_commands(500)
    best = math.inf
    for _ in range(args.repeats):
        hal = BenchHal(full_duty_counts)
        firmware = Firmware(hal, config)
        total = timed(args.periods, firmware.tick, hal, ticks, tick_ms, commands)
        harness = timed(args.periods, lambda: None, BenchHal(full_duty_counts), ticks,
                        tick_ms, commands)
        best = min(best, (total - harness) / args.periods / 1000.0)
        if firmware.counters.frames_ok["command"] != args.periods:
            raise SystemExit(f"bench broken: {firmware.counters}")
    print(f"firmware: {best:.2f} us per {config.timing.period_ms} ms period (8 tasks, "
          f"{ticks} ticks), {best / ticks:.2f} us per tick, "
          f"{100.0 * best / (config.timing.period_ms * 1000.0):.3f} % of one core; "
          f"best of {args.repeats} x {args.periods} periods")


if __name__ == "__main__":
    cli.run(main)
