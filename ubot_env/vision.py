"""The shared vision server: noisy, late, sometimes missing frames of the true poses.

A camera above the field captures the robots and the ball at a fixed frame
rate; each frame is stamped with its capture time, then arrives at the team
server after a latency (fixed plus jitter). Frames arrive in order, so a late
frame holds back the ones behind it. Objects go undetected now and then, and
whole frames are dropped. Two profiles: ``lab`` (the paper's set-up, frames up
to 1 s late) and ``ssl`` (a modern SSL-Vision: about 35 ms, 1.5 mm, 60 fps).

Faults for reliability tests (issue 9): an outage, a window in which the camera
delivers nothing (``outage_start_ms``, ``outage_ms``, counted from ``reset``);
latency beyond the command packet's 999 ms age field (``latency_ms`` up to 5 s:
the team server then sends no vision at all, see ``RobotClient``); and heavy
jitter (``jitter_ms``; frames still arrive in order, so they bunch up).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, Final

import numpy as np
from mypy_extensions import mypyc_attr

from teamserver.vision import VisionFrame  # noqa: F401 - re-exported: what the server delivers
from ubot_env.random_draws import IntegerDraws, draws_for
from ubot_env.vision_profiles import (  # noqa: F401 - re-exported: the profiles' home
    VISION_PROFILES,
    VisionProfile,
    vision_profile,
)

# math functions without a mypyc primitive, bound once: compiled, math.<name>(...) looks
# the name up in the module at every call, a third of the call's cost.
_remainder: Final = math.remainder

NEVER_MS: Final = 1 << 62  # ms; "no frame in flight", later than any simulation time
_TWO_PI: Final = 2 * math.pi  # rad


@mypyc_attr(serializable=True)  # pickles without calling __init__
class VisionServer:
    """Captures the world at the profile's frame rate and delivers frames late, in order.

    Call :meth:`capture` every substep with the world's time (it does work
    only on capture instants) and :meth:`poll` to get what has arrived. A caller
    stepping fast may check ``next_capture_ms`` and ``next_arrival_ms`` (read-only:
    the next capture instant, and when the oldest frame in flight arrives) and call
    only when one is due.
    """

    def __init__(self, profile: str | VisionProfile, n_robots: int,
                 rng: np.random.Generator) -> None:
        self.profile = vision_profile(profile)
        self.n_robots = n_robots
        self.rng = rng
        self._draws: IntegerDraws | None = None
        self._in_flight: deque[VisionFrame] = deque()
        self._frame = 0  # frames captured so far
        self._epoch_ms = 0  # capture times count from here
        self.next_capture_ms = 0
        self.next_arrival_ms = NEVER_MS
        self._last_arrival_ms = -1
        self.frames_dropped = 0
        self.frames_blacked_out = 0  # captured during the profile's outage

    @property
    def profile(self) -> VisionProfile:
        return self._profile

    @profile.setter
    def profile(self, profile: VisionProfile) -> None:
        # The fields each capture reads, kept native (a VisionProfile field is a read by name).
        self._profile = profile
        self._frame_rate = profile.frame_rate
        self._latency_ms = profile.latency_ms
        self._jitter_ms = profile.jitter_ms
        self._position_noise = profile.position_noise
        self._heading_noise = profile.heading_noise
        self._ball_noise = profile.ball_noise
        self._frame_drop = profile.frame_drop
        self._detection_miss = profile.detection_miss
        self._unseen_latency_ms = profile.unseen_latency_ms
        self._outage_start_ms = profile.outage_start_ms
        self._outage_ms = profile.outage_ms

    def reset(self, now_ms: int, rng: np.random.Generator | None = None) -> None:
        if rng is not None:
            self.rng = rng
        self._in_flight.clear()
        self._frame = 0
        self._epoch_ms = now_ms
        self.next_capture_ms = now_ms
        self.next_arrival_ms = NEVER_MS
        self._last_arrival_ms = -1
        self.frames_dropped = 0
        self.frames_blacked_out = 0

    def due(self, now_ms: int) -> bool:
        return now_ms >= self.next_capture_ms

    def capture(self, now_ms: int, poses: Any, ball_xy: Any) -> None:
        """Capture a frame if one is due at ``now_ms``; ``poses`` is (n, 3) true x, y, θ
        (an array or nested sequences), ``ball_xy`` the ball's x, y (any pair of numbers:
        the arena passes an array's slice)."""
        if now_ms < self.next_capture_ms:
            return
        self._frame += 1
        # Integer arithmetic: frame k is captured at epoch + floor(k·1000/fps) ms.
        self.next_capture_ms = self._epoch_ms + self._frame * 1000 // self._frame_rate
        rng = self.rng
        draws = self._draws = draws_for(self._draws, rng)  # set up once per generator
        if self._outage_ms and self._outage_start_ms is not None:
            since = now_ms - self._epoch_ms - self._outage_start_ms
            if 0 <= since < self._outage_ms:
                self.frames_blacked_out += 1
                return
        if self._frame_drop and draws.random() < self._frame_drop:  # rng.random()
            self.frames_dropped += 1
            return
        n = self.n_robots
        # Python floats from here (unboxed, once compiled): the same arithmetic as on numpy
        # scalars, at a fraction of the cost per operation.
        noise: list[float] = rng.standard_normal(3 * n + 2).tolist()
        miss: float = self._detection_miss
        misses: list[bool] = ([u < miss for u in rng.random(n + 1).tolist()] if miss
                              else [False] * (n + 1))
        position_noise: float = self._position_noise
        heading_noise: float = self._heading_noise
        rows: list[list[float]] = np.asarray(poses, dtype=np.float64).tolist()
        robots: list[tuple[float, float, float] | None] = []
        for i in range(n):
            if misses[i]:
                robots.append(None)
                continue
            row = rows[i]
            x: float = row[0]
            y: float = row[1]
            theta: float = row[2]
            robots.append((
                x + position_noise * noise[3 * i],
                y + position_noise * noise[3 * i + 1],
                _remainder(theta + heading_noise * noise[3 * i + 2], _TWO_PI),
            ))
        ball: tuple[float, float] | None = None
        if not misses[n]:
            bx: float = float(ball_xy[0])
            by: float = float(ball_xy[1])
            ball_noise: float = self._ball_noise
            ball = (bx + ball_noise * noise[3 * n], by + ball_noise * noise[3 * n + 1])
        latency = self._latency_ms
        if self._jitter_ms:
            latency += draws.integer(self._jitter_ms + 1)  # int(rng.integers(0, jitter + 1))
        arrival = max(now_ms + latency, self._last_arrival_ms)  # in order
        self._last_arrival_ms = arrival
        if not self._in_flight:
            self.next_arrival_ms = arrival  # in order: the head stays the first to arrive
        self._in_flight.append(VisionFrame(self._frame, now_ms + self._unseen_latency_ms, arrival,
                                           tuple(robots), ball))

    def poll(self, now_ms: int) -> list[VisionFrame]:
        """Frames that have arrived by ``now_ms``, oldest first."""
        if now_ms < self.next_arrival_ms:
            return []
        out = []
        q = self._in_flight
        while q and q[0].arrival_ms <= now_ms:
            out.append(q.popleft())
        self.next_arrival_ms = q[0].arrival_ms if q else NEVER_MS
        return out
