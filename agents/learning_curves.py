"""Learning curves of training runs: the score rate against the evaluation opponent versus
robot-decisions, one line per run (seed), with each point's Wilson 95 % interval.

A run folder (``ubot_cli.train_strategy --out``) has ``evaluations.json``: one row per
periodic evaluation (``agents.callbacks.Evaluation``), at the robot-decisions trained so
far. A run that started from a clone (``imitation_matches``) also has ``imitation.json``;
its clone (the final one, or the last round evaluated) is drawn at 0 decisions of
reinforcement learning, as a hollow marker, so the curve shows where RL started from. A run
that went on from a policy file with RL behind it (``start_from`` a checkpoint) continues
that file's count: its points are drawn from the file's robot-decisions on.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

BAR = 0.5  # the bar: a score rate whose interval's lower bound is above it beats the opponent


@dataclass(frozen=True)
class CurvePoint:
    decisions: int  # robot-decisions of RL so far
    score_rate: float  # (W + D/2) / N against the opponent
    low: float  # Wilson 95 % interval of the score rate
    high: float
    wall_s: float | None = None  # s of training wall time so far (None: not recorded)


@dataclass(frozen=True)
class Curve:
    label: str
    opponent: str
    points: list[CurvePoint]  # by decisions
    clone: CurvePoint | None = None  # the warm start's last evaluation, at 0 decisions
    start: int = 0  # robot-decisions of RL in the policy file the run started from


def decisions_in(policy: Path) -> int:
    """Robot-decisions of RL an SB3 policy file was trained for (0 for a clone, or a file
    that does not say)."""
    try:
        with zipfile.ZipFile(policy) as archive:
            return int(json.loads(archive.read("data")).get("num_timesteps") or 0)
    except (OSError, KeyError, ValueError, TypeError, zipfile.BadZipFile):
        return 0


def start_of(folder: Path) -> int:
    """Where a run's count starts: the RL in its ``start_from`` file, found as written or
    beside the run folder's parents (the path is the one given to the training)."""
    config = folder / "config.json"
    try:
        start_from = json.loads(config.read_text(encoding="utf-8")).get("start_from")
    except (OSError, ValueError, AttributeError):
        return 0
    if not start_from:
        return 0
    for base in (Path.cwd(), *folder.resolve().parents):
        candidate = base / start_from
        if candidate.is_file():
            return decisions_in(candidate)
    return 0


def read_curve(folder: str | Path, label: str | None = None) -> Curve:
    """The curve of the run in ``folder``; ValueError naming the file if it has none."""
    folder = Path(folder)
    path = folder / "evaluations.json"
    if not path.is_file():
        raise ValueError(f"{folder}: no evaluations.json (was the run trained with "
                         f"eval_every > 0?)")
    try:
        rows = json.loads(path.read_text(encoding="utf-8"))
        points = sorted((CurvePoint(int(r["step"]), float(r["score_rate"]),
                                    *map(float, r["score_interval"]), r.get("wall_s"))
                         for r in rows), key=lambda p: p.decisions)
        opponents = {r.get("opponent", "baseline") for r in rows}
    except (ValueError, KeyError, TypeError) as error:
        raise ValueError(f"{path} is not an evaluation history ({error})") from None
    if len(opponents) > 1:
        raise ValueError(f"{path}: evaluations against more than one opponent "
                         f"({', '.join(sorted(opponents))})")
    clone = None
    imitation = folder / "imitation.json"
    if imitation.is_file():
        report = json.loads(imitation.read_text(encoding="utf-8"))
        evaluated = [r["evaluation"] for r in [*report.get("rounds", []),
                                                report.get("final") or {}]
                     if r.get("evaluation")]
        if evaluated:
            e = evaluated[-1]
            clone = CurvePoint(0, float(e["score_rate"]), *map(float, e["score_interval"]))
    start = start_of(folder)
    if start:
        points = [CurvePoint(p.decisions + start, p.score_rate, p.low, p.high, p.wall_s)
                  for p in points]
    return Curve(label or folder.name, next(iter(opponents), "baseline"), points, clone, start)


def plot_curves(curves: list[Curve], path: str | Path, title: str | None = None) -> Path:
    """One line per curve, its interval as a band, the 50 % bar dashed; written to ``path``."""
    if not curves:
        raise ValueError("plot_curves needs at least one curve")
    opponents = sorted({c.opponent for c in curves})
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k, curve in enumerate(curves):
        colour = f"C{k}"
        xs = [p.decisions / 1e6 for p in curve.points]
        ax.plot(xs, [100 * p.score_rate for p in curve.points], "o-", color=colour,
                label=curve.label, markersize=4)
        ax.fill_between(xs, [100 * p.low for p in curve.points],
                        [100 * p.high for p in curve.points], color=colour, alpha=0.15)
        if curve.clone is not None:
            ax.plot([0.0], [100 * curve.clone.score_rate], "o", markerfacecolor="none",
                    color=colour)
            if curve.points:
                ax.plot([0.0, xs[0]], [100 * curve.clone.score_rate,
                                       100 * curve.points[0].score_rate],
                        ":", color=colour)
    ax.axhline(100 * BAR, color="grey", linestyle="--", linewidth=1, label="50 % (the bar)")
    ax.set_xlabel("robot-decisions of RL (millions)")
    ax.set_ylabel(f"score rate vs {', '.join(opponents)} (%)")
    ax.set_ylim(0, 100)
    ax.set_xlim(left=0)
    ax.grid(alpha=0.3)
    ax.set_title(title or "Learning curves (bands: Wilson 95 %; hollow: the clone RL started "
                          "from)", fontsize=10)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def curve_table(curves: list[Curve]) -> str:
    """A markdown table: per run, its clone, its last and its best evaluation."""
    lines = ["| run | opponent | clone | evaluations | last (decisions) | best (decisions) |",
             "| --- | --- | ---: | ---: | ---: | ---: |"]

    def cell(p: CurvePoint | None, at: bool = True) -> str:
        if p is None:
            return "—"
        text = f"{100 * p.score_rate:.1f} % ({100 * p.low:.0f}–{100 * p.high:.0f})"
        return f"{text} at {p.decisions:,}" if at else text

    for c in curves:
        best = max(c.points, key=lambda p: p.score_rate, default=None)
        lines.append(f"| {c.label} | {c.opponent} | {cell(c.clone, at=False)} | "
                     f"{len(c.points)} | {cell(c.points[-1] if c.points else None)} | "
                     f"{cell(best)} |")
    return "\n".join(lines) + "\n"
