"""One camera frame as a team server receives it, from the simulated vision server
(``ubot_env.vision``) or from SSL-Vision over UDP (``fieldlink.vision_udp``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from teamserver.records import Record


@dataclass(init=False, unsafe_hash=True)
class VisionFrame(Record):
    """One camera frame as the team server receives it. Missing objects are None."""

    frame_number: Final[int]
    capture_ms: Final[int]  # ms, the capture stamp: the clock at capture plus the unseen latency
    arrival_ms: Final[int]  # ms, when it reaches the team server
    robots: Final[tuple[tuple[float, float, float] | None, ...]]  # (x m, y m, θ rad) per id
    ball: Final[tuple[float, float] | None]  # (x m, y m)

    def __init__(self, frame_number: int, capture_ms: int, arrival_ms: int,
                 robots: tuple[tuple[float, float, float] | None, ...],
                 ball: tuple[float, float] | None) -> None:
        self.frame_number = frame_number
        self.capture_ms = capture_ms
        self.arrival_ms = arrival_ms
        self.robots = robots
        self.ball = ball
