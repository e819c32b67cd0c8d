"""Learning curves of training runs in one figure, and a table of them.

    python -m ubot_cli.plot_learning out/train/pure_s1 out/train/pure_s2 out/train/pure_s3 \
        --out docs/images/learning_pure.png
    python -m ubot_cli.plot_learning out/train/residual_s1 --labels "residual, seed 1"

Each run folder's ``evaluations.json`` (the periodic evaluations ``train_strategy`` writes)
is one line: the score rate against the evaluation opponent versus robot-decisions of RL,
its Wilson 95 % interval as a band; a run warm-started from a clone shows the clone's last
evaluation at 0 (``agents.learning_curves``). The table (clone, last and best evaluation
per run) is printed, and written beside the figure as ``<name>.md``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from agents.learning_curves import curve_table, plot_curves, read_curve
from ubot_cli import cli


def build_parser() -> cli.ArgumentParser:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="training run folders")
    parser.add_argument("--labels", nargs="+", help="one label per run (default: its folder)")
    parser.add_argument("--out", type=Path, default=Path("out/learning_curves.png"),
                        help="the figure (.png); the table goes beside it as .md")
    parser.add_argument("--title", help="the figure's title")
    return parser


def main(argv: list[str] | None = None) -> dict:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.labels is not None and len(args.labels) != len(args.runs):
        parser.error(f"--labels: one per run ({len(args.runs)} runs, "
                     f"{len(args.labels)} labels)")
    problem = cli.output_problem(args.out, suffixes=(".png",))
    if problem:
        parser.error(f"--out: {problem}")
    labels = args.labels or [None] * len(args.runs)
    try:
        curves = [read_curve(run, label) for run, label in zip(args.runs, labels, strict=True)]
    except ValueError as error:
        parser.error(str(error))
    figure = plot_curves(curves, args.out, args.title)
    table = curve_table(curves)
    cli.write_atomically(figure.with_suffix(".md"), table)
    print(table + f"\nwrote {figure} and {figure.with_suffix('.md')}")
    return {"figure": str(figure), "table": table, "curves": curves}


if __name__ == "__main__":
    cli.run(main)
