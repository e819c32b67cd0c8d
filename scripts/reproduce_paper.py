"""Reproduce the paper's Section 4 on the simulated U-bot, with lab and SSL vision.

Prints the paper's figures beside ours (markdown), writes them as JSON, and
saves plots: the moves' trajectories and times, wheel-speed and position step
responses taken over the online tuning protocol, and the delayed-vision
fusion at work.

    python -m scripts.reproduce_paper [--tries 20] [--seed 0] [--out out/paper]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict
from pathlib import Path

from ubot_env.plots import plot_fusion, plot_moves, plot_step_responses
from ubot_env.section4 import fusion_trace, markdown_table, run_section4, step_response


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=int, default=20, help="tries per move (paper: 20)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--vision", nargs="+", default=["lab", "ssl"],
                        help="vision profiles to run (lab, ssl, ideal)")
    parser.add_argument("--out", type=Path, default=Path("out/paper"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    start = time.perf_counter()
    reports = []
    for vision in args.vision:
        print(f"running the Section 4 protocol with {vision} vision ...", flush=True)
        reports.append(run_section4(vision, tries=args.tries, seed=args.seed, record=True))
    table = markdown_table(reports)
    print()
    print(table)

    (args.out / "section4.md").write_text(table + "\n")
    (args.out / "section4.json").write_text(json.dumps({
        "seed": args.seed, "tries": args.tries,
        "summary": {r.vision: r.summary() for r in reports},
        "trials": {r.vision: {"short": [_trial(t) for t in r.short],
                              "long": [_trial(t) for t in r.long],
                              "drift": [asdict(d) for d in r.drift]} for r in reports},
    }, indent=2))
    for report in reports:
        plot_moves(report, args.out / f"moves_{report.vision}.png")
    plot_step_responses(step_response("w1", 0.8, 1.0, seed=args.seed),
                        step_response("x", 0.5, 2.0, seed=args.seed),
                        args.out / "step_responses.png")
    plot_fusion({v: fusion_trace(v, args.seed) for v in args.vision}, args.out / "fusion.png")
    print(f"\nwrote {args.out}/: section4.md, section4.json, moves_*.png, step_responses.png, "
          f"fusion.png ({time.perf_counter() - start:.0f} s)")


def _trial(trial) -> dict:
    d = asdict(trial)
    d.pop("trace")
    return d


if __name__ == "__main__":
    main()
