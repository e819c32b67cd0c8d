"""Benchmark the robots in the loop: four U-bots with firmware, radios and lab vision.

Times ``Arena(robots=4, vision="lab")`` with all four team-server clients busy: each
gets a new target every 100 ms (robots driving round circles through the centre spot),
dribblers on, and a kick-on-ball armed now and then. Prints, from one run, microseconds
per 20 ms tick and the real-time factor of the arena, of the plant alone
(``ubot_cli.bench_physics``: wheel kernel, bulk I/O, pymunk) and of bare ``Space.step``,
and the arena's ratio to both. The goal for the arena is at least 100× real time on one core.

    python -m ubot_cli.bench_arena [--ticks 2500] [--repeats 5] [--json out/bench_arena.json]
"""

from __future__ import annotations

from pathlib import Path

from ubot_cli import cli
from ubot_cli.bench_table import (
    TIMING_COLUMNS,
    check_json_output,
    print_table,
    report_goal,
    write_json,
)
from ubot_env.benchmark import (
    add_ratios,
    bench_arena,
    bench_bare,
    bench_plant,
    best_us_per_tick,
    duty_table,
    fresh_arena,
    target_table,
)

GOAL_RTF = 100


def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=cli.positive_int, default=2500,
                        help="20 ms ticks per repeat")
    parser.add_argument("--repeats", type=cli.positive_int, default=5,
                        help="best of this many repeats")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    check_json_output(parser, args.json)

    targets = target_table(args.ticks)
    duties = duty_table(args.ticks)
    bench_arena(50, targets)  # compile and warm up
    bench_plant(50, duties)
    tick_s = fresh_arena().world.params.timing.tick_ms / 1000.0
    runs = {"bare pymunk": lambda: bench_bare(args.ticks),
            "plant": lambda: bench_plant(args.ticks, duties),
            "arena": lambda: bench_arena(args.ticks, targets)}
    rows = {name: {"us_per_tick": best_us_per_tick(run, args.ticks, args.repeats)}
            for name, run in runs.items()}
    add_ratios(rows, tick_s, {"ratio_to_bare": "bare pymunk", "ratio_to_plant": "plant"})
    print(f"4 U-bots in the loop, lab vision, {args.ticks} ticks of 20 ms, "
          f"best of {args.repeats}, one core")
    print_table(rows, (*TIMING_COLUMNS, ("× plant", "ratio_to_plant", ".2f")))
    report_goal("arena", rows["arena"]["real_time_factor"], GOAL_RTF)
    write_json(args.json, rows)
    return rows


if __name__ == "__main__":
    cli.run(main)
