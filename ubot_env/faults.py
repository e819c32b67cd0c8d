"""Faults of the link and the camera, and the paper's Section 4 moves run under each
(issue 9, reliability).

A :class:`Fault` is configuration only: the Bluetooth link's parameters, the vision
profile and the firmware configuration the robot runs with. :func:`fault_catalogue`
lists the ones ``ubot_cli/fault_table.py`` tabulates in docs/reliability.md; each is built
on a base vision profile (``ssl`` by default, so a row shows the fault and nothing else).
:func:`run_fault` runs the Section 4 move protocol under one and reports, besides the
paper's times and heading errors, how far the robot ever strayed from its path: a robot
that "runs away" shows there.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from controllers import FirmwareConfig
from controllers.config import Link
from ubot_env.arena import Arena
from ubot_env.bluetooth_link import LinkParams
from ubot_env.section4 import HEADING_OFFSETS, MoveTrial, move_directions, run_move
from ubot_env.vision import VisionProfile, vision_profile

SETTLE_MS = 1500  # run_move's default settle before the goal is commanded
DIES_INTO_MOVE_MS = 500  # a dying link dies this long after the goal was commanded
WATCHDOG_MS = 200  # ms; 12 command periods at 60/s, 10 firmware periods


@dataclass(frozen=True)
class Fault:
    """One fault: what the link, the camera and the firmware are."""

    name: str
    what: str  # one line for the table
    link: LinkParams = dataclasses.field(default_factory=LinkParams)
    vision: VisionProfile = dataclasses.field(default_factory=VisionProfile)
    firmware: FirmwareConfig = dataclasses.field(default_factory=FirmwareConfig)


def fault_catalogue(vision: str | VisionProfile = "ssl") -> list[Fault]:
    """The faults of issue 9, on the base vision profile ``vision``."""
    base = vision_profile(vision)
    link = LinkParams()
    watchdog = FirmwareConfig(link=Link(watchdog_ms=WATCHDOG_MS))
    dies = dataclasses.replace(link, dies_after_ms=SETTLE_MS + DIES_INTO_MOVE_MS)

    def lossy(p: float) -> Fault:
        return Fault(f"loss {p:.0%}", f"each radio write lost with p = {p}",
                     dataclasses.replace(link, loss=p), base)

    return [
        Fault("none", "no fault", link, base),
        lossy(0.10), lossy(0.25), lossy(0.50),
        Fault("loss bursts", "Gilbert-Elliott: bursts begin p = 0.02 and end p = 1/30 per "
              "write (mean 0.5 s), all lost; 37.5 % lost overall",
              dataclasses.replace(link, burst_start=0.02, burst_end=1 / 30), base),
        Fault("corruption 0.1 %", "each byte has a bit flipped with p = 0.001 (3.6 % of "
              "commands)", dataclasses.replace(link, corruption=0.001), base),
        Fault("corruption 1 %", "each byte has a bit flipped with p = 0.01 (31 % of "
              "commands)", dataclasses.replace(link, corruption=0.01), base),
        Fault("link jitter 50 ms", "radio latency 8 + uniform [0, 50] ms",
              dataclasses.replace(link, jitter_ms=50), base),
        Fault("vision outage 2 s", "no frames captured from the goal command on, for 2 s",
              link, dataclasses.replace(base, outage_start_ms=SETTLE_MS, outage_ms=2000)),
        Fault("vision 1.2 s late", "every frame 1.2 s late: older than the packet's 999 ms, "
              "so the team server sends none", link,
              dataclasses.replace(base, latency_ms=1200, jitter_ms=0)),
        Fault("vision jitter 400 ms", "frame latency 35 + uniform [0, 400] ms (in order)",
              link, dataclasses.replace(base, jitter_ms=400)),
        Fault("dead link", f"the radio dies {DIES_INTO_MOVE_MS} ms into the move, for good",
              dies, base),
        Fault("dead link + watchdog", f"as above, the firmware's command watchdog at "
              f"{WATCHDOG_MS} ms", dies, base, watchdog),
    ]


@dataclass(frozen=True)
class FaultedMove:
    """One move under a fault: the paper's figures and how far the robot strayed."""

    trial: MoveTrial
    final_error: float  # m, true position to the goal when the try ended
    max_path_error: float  # m, the farthest the true position got from the start-goal segment
    finite: bool  # every recorded pose (true, fused, odometry) finite


@dataclass(frozen=True)
class FaultResult:
    fault: Fault
    short: list[FaultedMove]  # 0.5 m moves
    long: list[FaultedMove]  # 4 m moves

    def summary(self) -> dict[str, float]:
        def part(moves: list[FaultedMove], prefix: str) -> dict[str, float]:
            reached = [m.trial for m in moves if m.trial.reached_s is not None]
            return {
                f"{prefix}_tries": len(moves),
                f"{prefix}_reached": len(reached),
                f"{prefix}_time": max((t.reached_s for t in reached), default=math.nan),
                f"{prefix}_heading": max((abs(t.heading_error_deg) for t in reached),
                                         default=math.nan),
                f"{prefix}_final_error": max(m.final_error for m in moves),
                f"{prefix}_path_error": max(m.max_path_error for m in moves),
            }
        return {**part(self.short, "short"), **part(self.long, "long"),
                "finite": float(all(m.finite for m in self.short + self.long))}


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    s = np.clip(((points - a) @ ab) / float(ab @ ab), 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * ab), axis=1)


def faulted_move(arena: Arena, distance: float, direction: float, heading_offset: float,
                 seed: int, timeout_ms: int = 10_000) -> FaultedMove:
    """``section4.run_move`` with its trace, measured for straying."""
    trial = run_move(arena, distance, direction, heading_offset, seed, timeout_ms=timeout_ms,
                     record=True)
    half = np.array([math.cos(direction), math.sin(direction)]) * distance / 2
    true = trial.trace["true"]
    x, y, _ = arena.world.robot_pose(0)
    finite = all(bool(np.isfinite(trial.trace[k]).all()) for k in ("true", "fused", "odometry"))
    path = _segment_distance(true[:, :2], -half, half) if len(true) else np.zeros(1)
    return FaultedMove(trial, math.hypot(x - half[0], y - half[1]), float(path.max()),
                       finite and math.isfinite(x) and math.isfinite(y))


def run_fault(fault: Fault, tries: int = 8, seed: int = 0,
              timeout_ms: int = 10_000) -> FaultResult:
    """The Section 4 moves (0.5 m and 4 m, headings 0/45/90/180° in turn) under ``fault``,
    ``tries`` of each, with the same directions and seeds for every fault."""
    arena = Arena(1, vision=fault.vision, link=fault.link, firmware=fault.firmware)
    out = {}
    for distance, key in ((0.5, "short"), (4.0, "long")):
        rng = np.random.default_rng([seed, int(distance * 10)])
        directions = move_directions(distance, tries, rng)
        seeds = [int(s) for s in rng.integers(0, 2**31 - 1, tries)]
        out[key] = [faulted_move(arena, distance, directions[k], HEADING_OFFSETS[k % 4],
                                 seeds[k], timeout_ms) for k in range(tries)]
    return FaultResult(fault, out["short"], out["long"])


def markdown_table(results: list[FaultResult]) -> str:
    """One row per fault: the Section 4 figures under it, and how far the robot strayed."""
    rows = [
        "| fault | 0.5 m: reached, worst time | heading | 4 m: reached, worst time | heading "
        "| worst final error | worst path error |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]

    def reached(s, p):
        time = f"{s[f'{p}_time']:.2f} s" if s[f"{p}_reached"] else "—"
        return f"{s[f'{p}_reached']}/{s[f'{p}_tries']}, {time}"

    def heading(s, p):
        return f"{s[f'{p}_heading']:.1f}°" if s[f"{p}_reached"] else "—"

    for result in results:
        s = result.summary()
        final = max(s["short_final_error"], s["long_final_error"])
        path = max(s["short_path_error"], s["long_path_error"])
        rows.append(f"| {result.fault.name} | {reached(s, 'short')} | {heading(s, 'short')} | "
                    f"{reached(s, 'long')} | {heading(s, 'long')} | {1000 * final:.0f} mm | "
                    f"{1000 * path:.0f} mm |")
    return "\n".join(rows)
