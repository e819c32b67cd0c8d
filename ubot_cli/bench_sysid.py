"""Benchmark the identification over hidden robots: does it find what they are?

    python -m ubot_cli.bench_sysid [--robots 10] [--out out/sysid] [--jobs 2]

Robot ``i`` is ``calibrate --sim-random i``: a U-bot drawn from the manufacturing
tolerances with seed i, its plant hidden from the fit. For each: the calibration
experiment over its link, the fit (started away from the design, ``START_OFF``), then
per parameter the fitted value, its 95 % interval and its error against the hidden truth;
the time the experiment took on the robot and the floor it used (vision's view of its
centre, plus its radius); and the calibrated robot's
closed-loop wheel step responses against the hidden robot's, measured against the hidden
robot's own run-to-run noise (``ubot_env.sysid.validation``). Writes report.json and
errors.png / steps.png into --out, and prints the table.
"""

from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from ubot_cli import cli
from ubot_env.params import RobotParams
from ubot_env.sysid import experiment, fit, robot_file, validation
from ubot_env.sysid.loop import START_OFF, identify
from ubot_env.vision import vision_profile

TOLERANCE = 0.10  # relative, the issue's ±10 %
STEP_RATIO = 1.5  # the calibrated model's step RMS within 1.5× the robot's own noise
# Deviations whose truth scatters around zero: judged against their manufacturing spread.
ABSOLUTE = {"com_x": 3.0e-3, "com_y": 3.0e-3}  # m, ManufacturingTolerances.com_offset
NOT_SCORED = ("actuation_delay", "link_latency", "vision_latency")
# The plant parameters the issue asks for (±10 %): the motors' resistance and back-EMF
# (= torque) constant, the friction, the backlash, the inertia, each wheel's radius.
PLANT = ("motor_resistance_1", "motor_resistance_2", "motor_resistance_3", "back_emf_1",
         "back_emf_2", "back_emf_3", "coulomb_friction", "backlash", "body_inertia",
         "wheel_radius_1", "wheel_radius_2", "wheel_radius_3")



def _score(name: str, value: float, truth: float) -> dict:
    if name in ABSOLUTE:
        return {"error_abs": value - truth, "error_of_spread": (value - truth) / ABSOLUTE[name]}
    return {"error": value / truth - 1.0}


def bench_robot(index: int, vision: str) -> dict:
    """Calibrate hidden robot ``index`` and check the result; a JSON-able report."""
    design = RobotParams()
    hidden = experiment.hidden_robot(index, design)
    truth = fit.truth_values(hidden)
    profile = vision_profile(vision)
    truth["vision_latency"] = (profile.latency_ms + profile.jitter_ms / 2) / 1000
    calibrated, found = identify(hidden, index, design, vision, START_OFF)
    arena, record, result, fit_s = found["arena"], found["record"], found["fit"], found["fit_s"]
    on_robot_s = found["on_robot_s"]
    xy = np.array([(v[2], v[3]) for v in record.vision])
    floor = (float(np.ptp(xy[:, 0])) + 2 * design.radius, float(np.ptp(xy[:, 1]))
             + 2 * design.radius)
    # The robot file must carry it exactly.
    back = robot_file.robot_from_dict(json.loads(robot_file.robot_file_text(calibrated)))
    assert back == calibrated, "robot file round trip"
    params = {}
    for name, e in result.estimates.items():
        entry = {"value": e.value, "ci95": e.ci95, "unit": e.unit}
        if name in truth and name not in ("link_latency",):
            entry["truth"] = truth[name]
            entry["covered"] = bool(abs(e.value - truth[name]) <= e.ci95)
            if name not in NOT_SCORED:
                entry.update(_score(name, e.value, truth[name]))
        params[name] = entry
    params["link_latency"]["nominal"] = (arena.link_params.latency_ms
                                         + arena.link_params.jitter_ms / 2) / 1000
    params["vision_latency"]["error"] = result.vision_latency.value / truth[
        "vision_latency"] - 1
    # Step responses: the hidden robot's reference run against two more runs of itself (its
    # noise), of the calibrated robot and of the default design, on the same two seeds.
    reference = validation.wheel_steps(hidden, seed=5000 + index, vision=vision)
    seeds = [6000 + index, 7000 + index]  # two other runs of each, averaged
    repeats = [validation.wheel_steps(hidden, seed=s, vision=vision) for s in seeds]
    models = [validation.wheel_steps(calibrated, seed=s, vision=vision) for s in seeds]
    defaults = [validation.wheel_steps(design, seed=s, vision=vision) for s in seeds]
    model, default = models[0], defaults[0]

    def rms(runs) -> float:
        return float(np.mean([reference.rms_difference(r) for r in runs]))

    noise = rms(repeats)
    steps = {"noise_rms": noise, "calibrated_rms": rms(models), "default_rms": rms(defaults)}
    steps["calibrated_ratio"] = steps["calibrated_rms"] / noise
    steps["default_ratio"] = steps["default_rms"] / noise
    trace = {"t": reference.t.tolist(),
             **{f"{who}_{loop}": r.speeds[loop].tolist()
                for who, r in (("hidden", reference), ("calibrated", model),
                               ("default", default)) for loop in r.speeds}}
    return {"robot": index, "on_robot_s": on_robot_s, "floor_m": floor, "fit_s": fit_s,
            "residual_counts": result.residual_rms, "model_runs": result.iterations,
            "params": params, "steps": steps, "trace": trace}


def summarise(robots: list[dict]) -> dict:
    names = [n for n in robots[0]["params"] if "error" in robots[0]["params"][n]
             or "error_of_spread" in robots[0]["params"][n]]
    per_param = {}
    for name in names:
        key = "error_of_spread" if name in ABSOLUTE else "error"
        errors = [r["params"][name][key] for r in robots]
        covered = sum(r["params"][name].get("covered", False) for r in robots)
        per_param[name] = {"max_abs_error": max(abs(e) for e in errors),
                           "mean_error": float(np.mean(errors)),
                           "within_10pct": sum(abs(e) <= TOLERANCE for e in errors),
                           "ci_covers_truth": covered, "judged_by": key}
    ratios = [r["steps"]["calibrated_ratio"] for r in robots]
    return {
        "robots": len(robots),
        "params": per_param,
        "plant_params_all_within_10pct": all(per_param[n]["within_10pct"] == len(robots)
                                             for n in PLANT),
        "step_ratio_max": max(ratios), "step_ratio_mean": float(np.mean(ratios)),
        "step_ratio_within": sum(r <= STEP_RATIO for r in ratios),
        "default_step_ratio_mean": float(np.mean([r["steps"]["default_ratio"]
                                                  for r in robots])),
        "on_robot_s_max": max(r["on_robot_s"] for r in robots),
        "floor_m_max": [max(r["floor_m"][0] for r in robots),
                        max(r["floor_m"][1] for r in robots)],
        "planned_floor_m": 2 * experiment.CALIBRATION_PLAN.floor_extent(),
        "planned_duration_s": experiment.CALIBRATION_PLAN.duration,
        "fit_s_mean": float(np.mean([r["fit_s"] for r in robots])),
    }


def _plots(robots: list[dict], out: Path) -> None:
    import matplotlib.pyplot as plt

    from ubot_env.sysid.plots import plot_errors

    errors = {}
    for name, entry in robots[0]["params"].items():
        key = ("error_of_spread" if name in ABSOLUTE else "error")
        if key in entry:
            errors[name + (" (/3 mm)" if name in ABSOLUTE else "")] = [
                r["params"][name][key] for r in robots]
    plot_errors(errors, out / "errors.png", TOLERANCE,
                f"fitted vs hidden truth over {len(robots)} hidden robots")
    trace = robots[0]["trace"]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2), sharey=True)
    for ax, loop in zip(axes, ("w1", "w2", "w3"), strict=True):
        for who, style in (("hidden", "k."), ("calibrated", "C0-"), ("default", "C3--")):
            ax.plot(trace["t"], trace[f"{who}_{loop}"], style, ms=3, lw=1,
                    label={"hidden": "hidden robot", "calibrated": "calibrated model",
                           "default": "default robot"}[who])
        ax.set_title(f"{loop} step, 0.8 m/s (robot 0)")
        ax.set_xlabel("s")
    axes[0].set_ylabel("wheel speed, m/s")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "steps.png", dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = cli.ArgumentParser(prog="python -m ubot_cli.bench_sysid", description=__doc__)
    parser.add_argument("--robots", type=cli.positive_int, default=10)
    parser.add_argument("--first", type=cli.non_negative_int, default=0,
                        help="the first hidden robot's seed (robots FIRST .. FIRST+N-1)")
    parser.add_argument("--vision", choices=("lab", "ssl"), default="ssl")
    parser.add_argument("--jobs", type=cli.positive_int, default=1)
    parser.add_argument("--out", type=Path, default=Path("out/sysid"))
    args = parser.parse_args(argv)
    cli.check_output_folder(parser, "--out", args.out)
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        seeds = range(args.first, args.first + args.robots)
        robots = list(pool.map(bench_robot, seeds, [args.vision] * args.robots))
    summary = summarise(robots)
    summary["wall_s"] = time.perf_counter() - start
    report = {"summary": summary, "robots": [{k: v for k, v in r.items() if k != "trace"}
                                             for r in robots]}
    cli.write_atomically(args.out / "report.json", json.dumps(report, indent=1))
    _plots(robots, args.out)
    print(f"{'parameter':22s} {'max |err|':>10s} {'mean err':>9s} {'≤10 %':>6s} "
          f"{'CI covers':>9s}")
    for name, p in summary["params"].items():
        unit = "of 3 mm" if p["judged_by"] == "error_of_spread" else ""
        print(f"{name:22s} {100 * p['max_abs_error']:9.2f}% {100 * p['mean_error']:+8.2f}% "
              f"{p['within_10pct']:4d}/{len(robots)} {p['ci_covers_truth']:6d}/{len(robots)} "
              f"{unit}")
    print(f"step responses: calibrated/noise RMS max {summary['step_ratio_max']:.2f} "
          f"(mean {summary['step_ratio_mean']:.2f}; {summary['step_ratio_within']}/"
          f"{len(robots)} within {STEP_RATIO}); default robot/noise mean "
          f"{summary['default_step_ratio_mean']:.2f}")
    print(f"experiment: {summary['on_robot_s_max']:.1f} s on the robot (planned "
          f"{summary['planned_duration_s']:.1f} s); floor used at most "
          f"{summary['floor_m_max'][0]:.2f} m × {summary['floor_m_max'][1]:.2f} m "
          f"(planned square {summary['planned_floor_m']:.2f} m)")
    print(f"fit {summary['fit_s_mean']:.1f} s per robot; all {summary['wall_s']:.0f} s; "
          f"report {args.out / 'report.json'}")


if __name__ == "__main__":
    cli.run(main)
