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
from dataclasses import dataclass

import numpy as np

from controllers.param_checks import (
    require,
    require_int,
    require_non_negative,
    require_range,
)
from teamserver.vision import VisionFrame  # noqa: F401 - re-exported: what the server delivers
from ubot_env.random_draws import IntegerDraws, integer_draws

NEVER_MS = 1 << 62  # ms; "no frame in flight", later than any simulation time


@dataclass(frozen=True)
class VisionProfile:
    """How the camera and its pipeline behave."""

    name: str = "ssl"
    frame_rate: int = 60  # frames/s
    latency_ms: int = 35  # ms, the fixed part
    jitter_ms: int = 5  # ms; each frame's latency adds uniform [0, jitter]
    position_noise: float = 0.0015  # m, standard deviation per axis
    heading_noise: float = math.radians(0.5)  # rad, standard deviation
    ball_noise: float = 0.0015  # m, standard deviation per axis
    frame_drop: float = 0.01  # probability a whole frame is lost
    detection_miss: float = 0.01  # probability one object is missing from a frame
    # Latency the capture stamp does not see (exposure, the camera's transfer, buffering
    # before the vision software stamps the frame): each frame says it was captured this
    # much later than it was, so the age the team server sends is short by as much.
    # Part of latency_ms, not added to it.
    unseen_latency_ms: int = 0  # ms
    # An outage: frames captured from outage_start_ms after reset, for outage_ms, never
    # arrive (a camera or vision PC down). None: none.
    outage_start_ms: int | None = None  # ms after VisionServer.reset
    outage_ms: int = 0  # ms

    def __post_init__(self) -> None:
        require_int(self, "frame_rate", 1, 1000)
        require_int(self, "latency_ms", 0, 5000)
        require_int(self, "jitter_ms", 0, 5000)
        require_non_negative(self, "position_noise", "heading_noise", "ball_noise")
        require_range(self, "frame_drop", 0.0, 1.0)
        require_range(self, "detection_miss", 0.0, 1.0)
        require(self, "name", bool(self.name), "must not be empty")
        if self.outage_start_ms is not None:
            require_int(self, "outage_start_ms", 0)
        require_int(self, "outage_ms", 0)
        require_int(self, "unseen_latency_ms", 0, 5000)
        require(self, "unseen_latency_ms", self.unseen_latency_ms <= self.latency_ms,
                f"must not exceed latency_ms ({self.latency_ms} ms), which includes it")


VISION_PROFILES = {
    # The paper's lab: SSL-Vision error under 5 mm but up to 1 s late (Sec. 3.2).
    # Ours: a 30 fps camera, latency uniform over 0.5–0.99 s so that the command
    # packet's 3-digit age still holds every frame, 2 mm of noise, and the orientation
    # noise that goes with it in ER-Force's calibrated model (0.01 rad per 1.3 mm):
    # 0.0154 rad, 0.88°.
    "lab": VisionProfile(
        name="lab", frame_rate=30, latency_ms=500, jitter_ms=490, position_noise=0.002,
        heading_noise=0.002 * 0.01 / 0.0013, ball_noise=0.002, frame_drop=0.02,
        detection_miss=0.02,
    ),
    # A modern SSL-Vision set-up, as the ER-Force simulator's calibrated "Realistic" profile
    # models one (robotics-erlangen/framework, config/simulator-realism/Realistic.txt):
    # 35 ms of delay plus up to 10 ms of processing, 1.3 mm / 0.01 rad noise on robots,
    # 1.4 mm on the ball; 60 frames/s as grSim and SSL cameras run.
    "ssl": VisionProfile(
        name="ssl", frame_rate=60, latency_ms=35, jitter_ms=10, position_noise=0.0013,
        heading_noise=0.01, ball_noise=0.0014,
    ),
    # Perfect, immediate vision: for tests that isolate the robot from the camera.
    "ideal": VisionProfile(
        name="ideal", frame_rate=50, latency_ms=0, jitter_ms=0, position_noise=0.0,
        heading_noise=0.0, ball_noise=0.0, frame_drop=0.0, detection_miss=0.0,
    ),
}


def vision_profile(profile: str | VisionProfile) -> VisionProfile:
    if isinstance(profile, VisionProfile):
        return profile
    try:
        return VISION_PROFILES[profile]
    except KeyError:
        raise ValueError(
            f"unknown vision profile {profile!r}; choose one of {sorted(VISION_PROFILES)}"
        ) from None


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
        self._draws_rng: np.random.Generator | None = None  # the generator _draws is for
        self._draws: IntegerDraws | None = None
        self._in_flight: deque[VisionFrame] = deque()
        self._frame = 0  # frames captured so far
        self._epoch_ms = 0  # capture times count from here
        self.next_capture_ms = 0
        self.next_arrival_ms = NEVER_MS
        self._last_arrival_ms = -1
        self.frames_dropped = 0
        self.frames_blacked_out = 0  # captured during the profile's outage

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

    def capture(self, now_ms: int, poses: np.ndarray, ball_xy: tuple[float, float]) -> None:
        """Capture a frame if one is due at ``now_ms``; ``poses`` is (n, 3) true x, y, θ."""
        if now_ms < self.next_capture_ms:
            return
        p = self.profile
        self._frame += 1
        # Integer arithmetic: frame k is captured at epoch + floor(k·1000/fps) ms.
        self.next_capture_ms = self._epoch_ms + self._frame * 1000 // p.frame_rate
        rng = self.rng
        if p.outage_ms and p.outage_start_ms is not None:
            since = now_ms - self._epoch_ms - p.outage_start_ms
            if 0 <= since < p.outage_ms:
                self.frames_blacked_out += 1
                return
        if p.frame_drop and rng.random() < p.frame_drop:
            self.frames_dropped += 1
            return
        n = self.n_robots
        # Python floats from here: the same arithmetic as on numpy scalars, at a fraction
        # of the cost per operation.
        noise = rng.standard_normal(3 * n + 2).tolist()
        miss = p.detection_miss
        misses = ([u < miss for u in rng.random(n + 1).tolist()] if miss
                  else [False] * (n + 1))
        position_noise, heading_noise, two_pi = p.position_noise, p.heading_noise, 2 * math.pi
        rows = np.asarray(poses).tolist()
        robots = []
        for i in range(n):
            if misses[i]:
                robots.append(None)
                continue
            x, y, theta = rows[i]
            robots.append((
                x + position_noise * noise[3 * i],
                y + position_noise * noise[3 * i + 1],
                math.remainder(theta + heading_noise * noise[3 * i + 2], two_pi),
            ))
        ball = None if misses[n] else (
            float(ball_xy[0] + p.ball_noise * noise[3 * n]),
            float(ball_xy[1] + p.ball_noise * noise[3 * n + 1]),
        )
        latency = p.latency_ms
        if p.jitter_ms:
            if self._draws_rng is not rng:  # set up for this generator once
                self._draws, self._draws_rng = integer_draws(rng), rng
            latency += self._draws(p.jitter_ms + 1)  # int(rng.integers(0, jitter + 1))
        arrival = max(now_ms + latency, self._last_arrival_ms)  # in order
        self._last_arrival_ms = arrival
        if not self._in_flight:
            self.next_arrival_ms = arrival  # in order: the head stays the first to arrive
        self._in_flight.append(VisionFrame(self._frame, now_ms + p.unseen_latency_ms, arrival,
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
