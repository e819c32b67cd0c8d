"""Reproduce the paper's Section 4 on the simulated U-bot: lab vision, SSL vision, vision off.

Prints the paper's figures beside ours (markdown, each row marked validation or input,
with its two-sided band checked), the physical bound of each move, and how the fusion
suffers from latency the vision stamps do not see; writes them as JSON, and saves plots:
the three vision columns side by side, each column's paths, wheel-speed and position step
responses taken over the online tuning protocol, and the delayed-vision fusion at work.

    python -m ubot_cli.reproduce_paper [--tries 20] [--seed 1] [--out out/paper]
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

from ubot_cli import cli
from ubot_env.section4 import (
    VISION_COLUMNS,
    age_sensitivity,
    fusion_trace,
    run_columns,
    step_response,
)
from ubot_env.section4_bands import bounds_table, check_bands, markdown_table, sensitivity_table


def main(argv: list[str] | None = None) -> int:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=cli.positive_int, default=20,
                        help="tries per move (paper: 20)")
    parser.add_argument("--seed", type=cli.non_negative_int, default=1,
                        help="the protocol's seed (docs/calibration.md: what other seeds give)")
    parser.add_argument("--vision", nargs="+", default=list(VISION_COLUMNS),
                        choices=["lab", "ssl", "off", "ideal"],
                        help="vision columns to run (off: dead reckoning alone)")
    parser.add_argument("--sensitivity-tries", type=cli.non_negative_int, default=10,
                        help="tries per move for the unseen-latency rows (0: skip them)")
    parser.add_argument("--robot", type=cli.robot_file, help="a robot file (robot.json from "
                        "ubot_cli.calibrate): run the protocol on that robot, exactly as "
                        "identified, every try (default: fresh robots built to the design)")
    parser.add_argument("--out", type=Path, default=Path("out/paper"))
    args = parser.parse_args(argv)
    twice = sorted({v for v in args.vision if args.vision.count(v) > 1})
    if twice:
        parser.error(f"--vision: {', '.join(twice)} given more than once")
    cli.check_output_folder(parser, "--out", args.out)
    args.out.mkdir(parents=True, exist_ok=True)
    # matplotlib: after the checks, so a mistake is told at once
    from ubot_env.plots import plot_columns, plot_fusion, plot_moves, plot_step_responses

    start = time.perf_counter()
    print(f"running the Section 4 protocol: {', '.join(args.vision)} ...", flush=True)
    robot = None
    if args.robot:
        from ubot_env.sysid.robot_file import read_robot_file

        robot = read_robot_file(args.robot)
    reports = run_columns(tuple(args.vision), tries=args.tries, seed=args.seed, record=True,
                          robot=robot)
    table = markdown_table(reports)
    checks = check_bands(reports)
    bounds = bounds_table(reports[0])
    sensitivity = []
    if args.sensitivity_tries:
        print("running the moves with latency the vision stamps do not see ...", flush=True)
        for vision, unseen in (("lab", (0, 100, 200, 400)), ("ssl", (0, 15, 35))):
            if vision in args.vision:
                sensitivity += age_sensitivity(vision, unseen, args.sensitivity_tries,
                                               args.seed, robot=robot)
    print()
    print(table)
    print("\nThe physical bound (the plant alone at full effort, its best direction):\n")
    print(bounds)
    if sensitivity:
        print("\nLatency the vision stamps do not see:\n")
        print(sensitivity_table(sensitivity))
    print("\nBands (two-sided; 'input' rows are what the model was calibrated to):")
    for check in checks:
        print(f"  {check}")
    failed = [c for c in checks if not c.ok]

    text = table + "\n\n" + bounds + "\n"
    if sensitivity:
        text += "\n" + sensitivity_table(sensitivity) + "\n"
    cli.write_atomically(args.out / "section4.md", text)
    cli.write_atomically(args.out / "section4.json", json.dumps({
        "seed": args.seed, "tries": args.tries, "robot": args.robot,
        "summary": {r.vision: r.summary() for r in reports},
        "bands": [{"row": c.band.key, "column": c.profile, "value": c.value,
                   "low": c.band.low, "high": c.band.high, "kind": c.band.kind,
                   "ok": c.ok} for c in checks],
        "sensitivity": [asdict(r) for r in sensitivity],
        "trials": {r.vision: {"short": [_trial(t) for t in r.short],
                              "long": [_trial(t) for t in r.long],
                              "drift": [asdict(d) for d in r.drift]} for r in reports},
    }, indent=2, default=_number))
    plot_columns(reports, args.out / "moves_columns.png")
    for report in reports:
        plot_moves(report, args.out / f"moves_{report.vision}.png")
    plot_step_responses(step_response("w1", 0.8, 1.0, seed=args.seed),
                        {v: step_response("x", 0.5, 2.0, vision=v,
                                          seed=args.seed) for v in args.vision},
                        args.out / "step_responses.png")
    plot_fusion({v: fusion_trace(v, args.seed) for v in args.vision}, args.out / "fusion.png")
    print(f"\nwrote {args.out}/: section4.md, section4.json, moves_columns.png, moves_*.png, "
          f"step_responses.png, fusion.png ({time.perf_counter() - start:.0f} s)")
    if failed:
        print(f"{len(failed)} rows outside their bands: "
              + ", ".join(f"{c.band.key} ({c.profile})" for c in failed))
        return 1
    return 0


def _trial(trial) -> dict:
    d = asdict(trial)
    d.pop("trace")
    return d


def _number(value):
    """numpy scalars in the summaries, as plain numbers."""
    return float(value)


def exit_with_status(argv: list[str] | None) -> None:
    status = main(argv)
    if status:
        raise SystemExit(status)  # rows outside their bands: a result, not a crash


if __name__ == "__main__":
    cli.run(exit_with_status)
