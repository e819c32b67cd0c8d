"""Benchmark the sim-to-real loop over hidden robots: are gains tuned on the calibrated
model worth it?

    python -m ubot_cli.bench_sim_to_real [--robots 10] [--trials 40] [--jobs 2]
                                         [--out out/sim_to_real]

Robot ``i`` is ``ubot-calibrate --sim-random i``: a U-bot drawn from the manufacturing
tolerances, its plant hidden. For each (``ubot_env.sysid.loop``):

1. identify it over its link (the calibration experiment and the fit) -> ``robot_i.json``;
2. tune the wheel gains three times, with the same search (CMA-ES from the defaults, the
   same seeds): on ``robot_i.json`` (what ``ubot-tune --robot robot_i.json`` tunes for), on
   the hidden robot's true plant (the best one could do), and on the design (what a user
   gets without calibrating);
3. send each gain set to the hidden robot over its link and run the tuning experiment there
   on five fresh episodes (the cost), and the Section 4 moves (the worst times).

Prints the table and writes report.json, the robot files and loop.png into --out.
"""

from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from controllers.config import FirmwareConfig
from ubot_cli import cli
from ubot_env.params import RobotParams
from ubot_env.sysid import experiment, loop, robot_file

WITHIN = 0.05  # the issue's: calibrated-model gains within 5 % of true-model gains
MODELS = ("calibrated", "true", "default")


def bench_robot(index: int, vision: str, trials: int, out: Path,
                design_tuned: loop.TunedGains) -> dict:
    """The loop on hidden robot ``index``; a JSON-able report. ``design_tuned``: the
    search on the design, the same for every robot (searched once)."""
    design = RobotParams()
    hidden = experiment.hidden_robot(index, design)
    wall = time.perf_counter()
    calibrated, info = loop.identify(hidden, index, design, vision, loop.START_OFF)
    files = {"calibrated": out / f"robot_{index}.json",
             "true": out / f"robot_{index}_truth.json"}
    cli.write_atomically(files["calibrated"], robot_file.robot_file_text(calibrated))
    cli.write_atomically(files["true"], robot_file.robot_file_text(loop.exact(hidden)))
    report = {"robot": index, "on_robot_s": info["on_robot_s"], "models": {}}
    defaults = {name: FirmwareConfig().gains.of(name) for name in ("w1", "w2", "w3")}
    report["untuned"] = loop.score_on_robot(hidden, defaults, vision)
    for model in MODELS:
        tuned = design_tuned if model == "default" else loop.tune(files[model], vision, trials)
        report["models"][model] = {
            "gains": loop.gains_json(tuned.gains)["w1"],
            "model_cost": tuned.model_cost,
            "on_robot": loop.score_on_robot(hidden, tuned.gains, vision),
            "section4": loop.section4_on_robot(hidden, tuned.gains, vision),
        }
    true_cost = report["models"]["true"]["on_robot"]["cost"]
    for entry in report["models"].values():
        entry["vs_true"] = entry["on_robot"]["cost"] / true_cost - 1.0
    report["wall_s"] = time.perf_counter() - wall
    return report


def summarise(robots: list[dict]) -> dict:
    def column(model: str) -> list[float]:
        return [r["models"][model]["vs_true"] for r in robots]

    calibrated, default = column("calibrated"), column("default")
    gain = [d - c for c, d in zip(calibrated, default, strict=True)]
    return {
        "robots": len(robots),
        "calibrated_vs_true_max": max(calibrated),
        "calibrated_vs_true_mean": float(np.mean(calibrated)),
        "calibrated_within": sum(c <= WITHIN for c in calibrated),
        "default_vs_true_max": max(default),
        "default_vs_true_mean": float(np.mean(default)),
        "calibrating_gains_mean": float(np.mean(gain)),
        "calibrated_better_than_default": sum(g > 0 for g in gain),
        "untuned_vs_true_mean": float(np.mean([
            r["untuned"]["cost"] / r["models"]["true"]["on_robot"]["cost"] - 1
            for r in robots])),
        "on_robot_s_max": max(r["on_robot_s"] for r in robots),
        "section4_long_time_max": {m: max(r["models"][m]["section4"]["long_time"]
                                          for r in robots) for m in MODELS},
        "section4_short_time_max": {m: max(r["models"][m]["section4"]["short_time"]
                                           for r in robots) for m in MODELS},
    }


def _plot(robots: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.arange(len(robots))
    fig, ax = plt.subplots(figsize=(8, 3.4))
    for k, (model, colour) in enumerate((("calibrated", "C0"), ("default", "C3"))):
        ax.bar(x + (k - 0.5) * 0.38, [100 * r["models"][model]["vs_true"] for r in robots],
               0.38, color=colour, label=f"gains tuned on the {model} model")
    ax.axhline(100 * WITHIN, color="k", ls=":", lw=1, label="5 %")
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xticks(x, [str(r["robot"]) for r in robots])
    ax.set_xlabel("hidden robot (--sim-random seed)")
    ax.set_ylabel("cost on the robot vs\ntrue-model gains, %")
    ax.set_title("wheel gains applied to each hidden robot over its link", fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = cli.ArgumentParser(prog="python -m ubot_cli.bench_sim_to_real",
                                description=__doc__)
    parser.add_argument("--robots", type=cli.positive_int, default=10)
    parser.add_argument("--trials", type=cli.positive_int, default=loop.TRIALS,
                        help="trials per search")
    parser.add_argument("--vision", choices=("lab", "ssl"), default="ssl")
    parser.add_argument("--jobs", type=cli.positive_int, default=1)
    parser.add_argument("--out", type=Path, default=Path("out/sim_to_real"))
    args = parser.parse_args(argv)
    cli.check_output_folder(parser, "--out", args.out)
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    n = args.robots
    design_tuned = loop.tune(None, args.vision, args.trials)
    with ProcessPoolExecutor(args.jobs) as pool:
        robots = list(pool.map(bench_robot, range(n), [args.vision] * n, [args.trials] * n,
                               [args.out] * n, [design_tuned] * n))
    summary = summarise(robots)
    summary["wall_s"] = time.perf_counter() - start
    summary["trials_per_search"] = args.trials
    cli.write_atomically(args.out / "report.json",
                         json.dumps({"summary": summary, "robots": robots}, indent=1))
    _plot(robots, args.out / "loop.png")
    print(f"{'robot':>5s} {'calibrated':>11s} {'default':>8s} {'untuned':>8s}   "
          f"(cost on the robot vs true-model gains)   4 m worst: cal / true / default")
    for r in robots:
        m = r["models"]
        untuned = r["untuned"]["cost"] / m["true"]["on_robot"]["cost"] - 1
        times = " / ".join(f"{m[k]['section4']['long_time']:.2f}" for k in MODELS)
        print(f"{r['robot']:5d} {100 * m['calibrated']['vs_true']:+10.2f}% "
              f"{100 * m['default']['vs_true']:+7.2f}% {100 * untuned:+7.2f}%   {times} s")
    print(f"calibrated within {100 * WITHIN:.0f} % of true: {summary['calibrated_within']}/{n} "
          f"(worst {100 * summary['calibrated_vs_true_max']:+.2f} %, mean "
          f"{100 * summary['calibrated_vs_true_mean']:+.2f} %); default-model gains: mean "
          f"{100 * summary['default_vs_true_mean']:+.2f} %, worst "
          f"{100 * summary['default_vs_true_max']:+.2f} %; calibrating is better on "
          f"{summary['calibrated_better_than_default']}/{n} robots, by "
          f"{100 * summary['calibrating_gains_mean']:.2f} points on average")
    print(f"on the robot: {summary['on_robot_s_max']:.1f} s of calibration; all "
          f"{summary['wall_s']:.0f} s; report {args.out / 'report.json'}")


if __name__ == "__main__":
    cli.run(main)
