"""Instructions per env step, counted by valgrind, for this checkout and others beside it.

A figure that does not move with the machine's load (``agents.instruction_count``): use it
to compare two versions of the code on a busy machine, where timings wander by more than
the change. Each checkout needs its own ``.venv`` (``make`` there); the first is the
reference of the ratio column.

    python -m ubot_cli.bench_instructions                          # this checkout
    python -m ubot_cli.bench_instructions --checkout ../main .     # main, then this one
    python -m ubot_cli.bench_instructions --workload random --steps 100

About 5 minutes per checkout and workload at the default 200 steps (valgrind runs Python
about 50 times slower).
"""

from __future__ import annotations

from pathlib import Path

from agents.instruction_count import (
    WORKLOADS,
    InstructionCountError,
    instructions_per_step,
    python_of,
)
from ubot_cli import cli
from ubot_cli.bench_table import check_json_output, print_table, write_json

COLUMNS = (("instructions/step", "per_step", ",.0f"), ("÷ the first", "ratio", ".3f"),
           ("compiled", "compiled", ""))


def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkout", type=Path, nargs="+", default=[Path(".")],
                        help="checkouts to count, each with its own .venv (default: this one)")
    parser.add_argument("--workload", choices=sorted(WORKLOADS), nargs="+",
                        default=["training"],
                        help="; ".join(f"{k}: {v}" for k, v in WORKLOADS.items()))
    parser.add_argument("--steps", type=cli.positive_int, default=200,
                        help="env steps counted (after 20 of warm-up)")
    parser.add_argument("--valgrind", help="the valgrind to run (default: the one on PATH)")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    check_json_output(parser, args.json)
    checkouts = list(dict.fromkeys(path.resolve() for path in args.checkout))  # each once
    for checkout in checkouts:
        try:
            python_of(checkout)
        except InstructionCountError as error:
            parser.error(f"--checkout: {error}")

    rows: dict[str, dict] = {}
    for workload in args.workload:
        first = None
        for checkout in checkouts:
            try:
                count = instructions_per_step(checkout, workload, args.steps, args.valgrind)
            except InstructionCountError as error:
                raise cli.UsageError(str(error)) from None
            first = first if first is not None else count.per_step
            rows[f"{workload}: {checkout}"] = {
                "workload": workload, "checkout": str(count.checkout),
                "per_step": count.per_step, "ratio": first / count.per_step,
                "compiled": "yes" if count.compiled else "no", "steps": args.steps}
    print(f"instructions per env step (callgrind), {args.steps} steps after 20 of warm-up; "
          "÷ the first: the first checkout's count over this one's (above 1: fewer)")
    print_table(rows, COLUMNS, name_width=max(12, *(len(name) for name in rows)))
    write_json(args.json, {"steps": args.steps, "rows": rows})
    return rows


if __name__ == "__main__":
    cli.run(main)
