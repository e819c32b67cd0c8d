"""One camera frame as a team server receives it, from the simulated vision server
(``ubot_env.vision``) or from SSL-Vision over UDP (``fieldlink.vision_udp``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class VisionFrame:
    """One camera frame as the team server receives it. Missing objects are None."""

    frame_number: int
    capture_ms: int  # ms, the capture stamp: the clock at capture plus the unseen latency
    arrival_ms: int  # ms, when it reaches the team server
    robots: tuple[tuple[float, float, float] | None, ...]  # (x m, y m, θ rad) per robot id
    ball: tuple[float, float] | None  # (x m, y m)
