"""Figures of the Section 4 reproduction: move trajectories, step responses, the fusion at work."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ubot_env.section4 import PAPER, REACH_RADIUS, MoveTrial, Section4Report  # noqa: E402

OFFSET_COLOURS = {0.0: "tab:blue", 45.0: "tab:orange", 90.0: "tab:green", 180.0: "tab:red"}


def plot_moves(report: Section4Report, path: Path) -> None:
    """Each try's true path (coloured by heading offset) and the time it took."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    for col, (trials, limit, name) in enumerate(
            ((report.short, PAPER["short_time"], "0.5 m"), (report.long, PAPER["long_time"],
                                                            "4 m"))):
        ax = axes[0, col]
        for t in trials:
            if "true" in t.trace and len(t.trace["true"]):
                xy = t.trace["true"]
                ax.plot(xy[:, 0], xy[:, 1], color=OFFSET_COLOURS[t.heading_offset], lw=1)
                gx = math.cos(t.direction) * t.distance / 2
                gy = math.sin(t.direction) * t.distance / 2
                ax.add_patch(plt.Circle((gx, gy), REACH_RADIUS, fill=False, color="grey", lw=0.5))
        ax.set_aspect("equal")
        ax.set_title(f"{name} moves, true paths ({report.vision} vision)")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax = axes[1, col]
        for k, t in enumerate(trials):
            if t.reached_s is not None:
                ax.bar(k, t.reached_s, color=OFFSET_COLOURS[t.heading_offset])
        ax.axhline(limit, color="k", ls="--", label=f"paper: ≤ {limit} s (worst of 20)")
        ax.set_xlabel("try")
        ax.set_ylabel("time to within 50 mm (s)")
        ax.legend(loc="lower right")
    handles = [plt.Line2D([], [], color=c, label=f"heading {int(o)}° to the motion")
               for o, c in OFFSET_COLOURS.items()]
    fig.legend(handles=handles, loc="upper center", ncol=4)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_step_responses(wheel, position, path: Path) -> None:
    """A wheel-speed step and an x-position step, as the robot streamed them over the link."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, response, unit, out_unit in ((axes[0], wheel, "wheel rim speed (m/s)", "duty"),
                                         (axes[1], position, "x (m)", "velocity command (m/s)")):
        t, setpoint, measured, output = response.columns()
        ax.plot(t, setpoint, "k--", label="set point")
        ax.plot(t, measured, "tab:blue", label="measured (robot's own)")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(unit)
        twin = ax.twinx()
        twin.plot(t, output, "tab:orange", alpha=0.6, label=out_unit)
        twin.set_ylabel(out_unit, color="tab:orange")
        ax.set_title(f"step test on loop {response.loop}, online tuning protocol")
        ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fusion(traces: dict[str, MoveTrial], path: Path) -> None:
    """Dead-reckoned and fused pose against the truth during a 4 m move, per vision profile."""
    fig, axes = plt.subplots(len(traces), 2, figsize=(11, 3.6 * len(traces)), squeeze=False)
    for row, (name, trial) in enumerate(traces.items()):
        tr = trial.trace
        t = tr["t"]
        for col, (k, label) in enumerate(((0, "x"), (1, "y"))):
            ax = axes[row, col]
            ax.plot(t, 1000 * (tr["odometry"][:, k] - tr["true"][:, k]), "tab:red",
                    label="dead reckoning − truth")
            ax.plot(t, 1000 * (tr["fused"][:, k] - tr["true"][:, k]), "tab:blue",
                    label="fused − truth")
            ax.axhline(0, color="k", lw=0.5)
            if trial.reached_s is not None:
                ax.axvline(trial.reached_s, color="grey", ls=":", label="within 50 mm")
            ax.set_xlabel("t (s)")
            ax.set_ylabel(f"{label} error (mm)")
            ax.set_title(f"4 m move, {name} vision: {label}")
            ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
