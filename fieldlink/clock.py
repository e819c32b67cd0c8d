"""How time passes on the field: the wall clock, optionally sped up for a simulated field.

On the field everything runs in real time: the robots' firmware ticks on its own crystal,
SSL-Vision stamps frames on the vision computer, and the team server counts integer ms on
its monotonic clock (``time.monotonic``, never the settable wall time). A simulated field
(:mod:`fieldlink.simulated_field`) paces its physics to the same kind of clock; with ``speed`` > 1
both ends count simulated ms ``speed`` times as fast as real ones, so a match can run
faster than real time as long as both are given the same factor (the team server's 60
commands a second, the robots' 20 ms periods and the vision latency all stay in simulated
time). ``speed`` < 1 slows everything down, for watching.
"""

from __future__ import annotations

import time


class ScaledClock:
    """Integer ms since the clock was made, ``speed`` times as fast as real time."""

    def __init__(self, speed: float = 1.0, start_ms: int = 0) -> None:
        if not (isinstance(speed, int | float) and 0.01 <= speed <= 100.0):
            raise ValueError(f"clock speed must be a number in 0.01..100 (got {speed!r})")
        self.speed = float(speed)
        self._start_ms = start_ms
        self._t0 = time.monotonic()

    def now_ms(self) -> int:
        return self._start_ms + int((time.monotonic() - self._t0) * 1000.0 * self.speed)

    def sleep_until(self, ms: int, longest_s: float = 0.1) -> None:
        """Sleep until the clock reads ``ms`` (at most ``longest_s`` of real time)."""
        wait = (ms - self.now_ms()) / 1000.0 / self.speed
        if wait > 0:
            time.sleep(min(wait, longest_s))
