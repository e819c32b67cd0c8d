"""The tuning report: gain sets side by side on the paper's Section 4 protocol, and their
step responses over the link.

The Section 4 figures here are the reproduction's (``ubot_env.section4``): 20 tries of each
move in random directions, on a robot that boots with the gains file (as a tuned robot
would), times and heading errors read from the true poses as the paper read them from
lag-compensated SSL-Vision. The search never sees these tries (its moves run along the
field's axes, measured on vision frames, with other seeds), so the report is a held-out
check. The step-response figures are what the robot streams back over its link.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from controllers import FirmwareConfig  # noqa: E402
from teamserver.tuning_features import (  # noqa: E402
    PAPER_LONG_HEADING,
    PAPER_LONG_TIME,
    PAPER_SHORT_HEADING,
    PAPER_SHORT_TIME,
    MoveOutcome,
    MoveSummary,
    Section4Cost,
)
from ubot_env.arena import Arena  # noqa: E402
from ubot_env.params import RobotParams  # noqa: E402
from ubot_env.section4 import move_protocol, physical_envelope, step_response  # noqa: E402

MOVE_TIMEOUT = 10.0  # s; section4.run_move's timeout


@dataclass(frozen=True)
class Section4Result:
    name: str
    vision: str
    summary: MoveSummary
    cost: float
    terms: dict[str, float]


def section4_result(name: str, config: FirmwareConfig, vision: str = "lab", tries: int = 20,
                    seed: int = 2015, cost: Section4Cost | None = None,
                    robot: RobotParams | None = None) -> Section4Result:
    """The 0.5 m and 4 m moves of Section 4 on a robot (default: the design) booted with
    ``config``."""
    cost = cost if cost is not None else Section4Cost()
    arena = Arena([robot] if robot is not None else 1, vision=vision, firmware=config)
    trials = move_protocol(arena, 0.5, tries, seed) + move_protocol(arena, 4.0, tries, seed + 1)
    summary = MoveSummary.of([MoveOutcome.from_trial(t) for t in trials], MOVE_TIMEOUT,
                             MOVE_TIMEOUT)
    return Section4Result(name, vision, summary, cost(summary), cost.terms(summary))


def markdown_table(results: list[Section4Result]) -> str:
    """One row per gain set: the paper's four figures (worst of the tries), the extras
    and the Section 4 cost."""
    head = ("| gains | vision | 0.5 m: time | 0.5 m: heading error | 4 m: time "
            "| 4 m: heading error | heading on the way | error 1 s later | Section 4 cost "
            "| paper's targets |")
    rows = [head, "|" + " --- |" * 10,
            f"| paper | | ≤ {PAPER_SHORT_TIME} s | < ±{math.degrees(PAPER_SHORT_HEADING):.0f}° "
            f"| ≤ {PAPER_LONG_TIME} s | < ±{math.degrees(PAPER_LONG_HEADING):.0f}° | | | | |"]
    for r in results:
        s = r.summary
        rows.append(
            f"| {r.name} | {r.vision} | {s.short_time:.2f} s ({s.short_reached}/{s.short_tries}) "
            f"| {math.degrees(s.short_heading):.1f}° "
            f"| {s.long_time:.2f} s ({s.long_reached}/{s.long_tries}) "
            f"| {math.degrees(s.long_heading):.1f}° | {math.degrees(s.heading_deviation):.1f}° "
            f"| {1000 * s.wait_error:.0f} mm | {r.cost:.3f} "
            f"| {'met' if s.meets_paper else 'missed'} |")
    return "\n".join(rows)


def bounds_json(robot: RobotParams | None = None) -> list[dict[str, float]]:
    """The bang-bang bounds of the robot's moves (default: the design; ``ubot_env.envelope``)."""
    _, bounds = physical_envelope(robot)
    return [{"distance": b.distance, "reach_s": b.reach_s, "stop_s": b.stop_s}
            for b in bounds]


def bound_table(results: list[Section4Result], robot: RobotParams | None = None) -> str:
    """Each gain set's worst time beside the physical bound: how far from the fastest
    possible move it is."""
    bounds = {b["distance"]: b for b in bounds_json(robot)}
    short, long = bounds[0.5], bounds[4.0]
    rows = ["| gains | vision | 0.5 m: worst | over the bound | 4 m: worst | over the bound |",
            "| --- | --- | --- | --- | --- | --- |",
            f"| fastest possible (within 50 mm; stopped on the goal) | | "
            f"{short['reach_s']:.2f} s; {short['stop_s']:.2f} s | | "
            f"{long['reach_s']:.2f} s; {long['stop_s']:.2f} s | |"]
    for r in results:
        s = r.summary
        rows.append(f"| {r.name} | {r.vision} | {s.short_time:.2f} s | "
                    f"{s.short_time / short['reach_s']:.2f}× | {s.long_time:.2f} s | "
                    f"{s.long_time / long['reach_s']:.2f}× |")
    return "\n".join(rows)


def gains_table(configs: Mapping[str, FirmwareConfig]) -> str:
    """kp, ki, kd, kff of each loop and the set-point shaping, one row per gain set."""
    loops = ("w1", "x", "th")
    head = ("| gains | " + " | ".join(f"{loop}: kp, ki, kd, kff" for loop in loops)
            + " | shaping: accel., braking (m/s²) |")
    rows = [head, "|" + " --- |" * (2 + len(loops))]
    for name, config in configs.items():
        cells = []
        for loop in loops:
            g = config.gains.of(loop)
            cells.append(f"{g.kp:.3g}, {g.ki:.3g}, {g.kd:.3g}, {g.kff:.3g}")
        limits = config.limits
        cells.append(f"{limits.max_acceleration:.3g}, {limits.max_deceleration:.3g}")
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


STEPS = (("w1", 0.5, 0.6, "wheel w1 rim speed (m/s)"),
         ("x", 0.5, 2.0, "x (m)"),
         ("th", math.pi / 2, 1.5, "heading θ (rad)"))


def plot_step_comparison(configs: Mapping[str, FirmwareConfig], path: Path,
                         vision: str = "lab", seed: int = 0,
                         robot: RobotParams | None = None) -> None:
    """A wheel step, an x step and a 90° turn for each gain set, as the robot streamed
    them back over its link (its own measurement)."""
    fig, axes = plt.subplots(1, len(STEPS), figsize=(13, 3.8))
    for ax, (loop, amplitude, duration, label) in zip(axes, STEPS, strict=True):
        for k, (name, config) in enumerate(configs.items()):
            t, setpoint, measured, _ = step_response(loop, amplitude, duration, vision, seed,
                                                     firmware=config, robot=robot).columns()
            if k == 0:
                ax.plot(t, [s - measured[0] for s in setpoint], "k--", lw=1, label="set point")
            ax.plot(t, [m - measured[0] for m in measured], lw=1.5, label=name)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"{label}, from the start")
        ax.set_title(f"step test on {loop} over the link")
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_search(values: list[float], path: Path, baselines: Mapping[str, float]) -> None:
    """Each trial's cost and the best so far, against the baselines' costs (trials far
    worse than the default are off the top)."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    best, so_far = [], math.inf
    for v in values:
        so_far = min(so_far, v)
        best.append(so_far)
    ax.plot(values, ".", color="tab:grey", ms=3, label="trial")
    ax.plot(best, color="tab:blue", label="best so far")
    for (name, value), colour in zip(baselines.items(), ("k", "tab:red", "tab:orange"),
                                     strict=False):
        ax.axhline(value, color=colour, ls="--", lw=1, label=name)
    finite = [v for v in values if math.isfinite(v)]
    if finite:  # the interesting part: near the best, up to twice the default's cost
        top = 2.0 * baselines.get("default", max(finite))
        ax.set_ylim(0.95 * min(finite), max(top, 1.05 * min(finite)))
    ax.set_xlabel("trial")
    ax.set_ylabel("env cost (mean over seeds)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
