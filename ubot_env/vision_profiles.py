"""How a camera and its pipeline behave: ``VisionProfile`` and the named profiles.

Kept apart from the vision server (``ubot_env.vision``, which mypyc compiles and which
re-exports all of this): a profile is configuration that users build, replace and compare,
so it keeps plain Python's semantics, its own checks naming a bad value included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers.param_checks import (
    require,
    require_int,
    require_non_negative,
    require_range,
)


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
