"""Benchmark the plant: four U-bots and a ball with motors driven, against bare pymunk.

Prints, from one run, microseconds per 20 ms tick and the real-time factor of
(a) ``Space.step`` alone over the same bodies and (b) the whole plant (wheel
kernel, bulk force writes and reads, pymunk), and their ratio. The goal for
the plant is at least 300× real time on one core.

    python -m ubot_cli.bench_physics [--ticks 5000] [--repeats 5] [--json out/bench.json]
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
    bench_bare,
    bench_plant,
    best_us_per_tick,
    duty_table,
)
from ubot_env.world import World


def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=cli.positive_int, default=5000,
                        help="20 ms ticks per repeat")
    parser.add_argument("--repeats", type=cli.positive_int, default=5,
                        help="best of this many repeats")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    check_json_output(parser, args.json)

    duties = duty_table(args.ticks)
    bench_plant(50, duties)  # compile and warm up
    tick_s = World(robots=0).params.timing.tick_ms / 1000.0
    rows = {
        "bare pymunk": {"us_per_tick": best_us_per_tick(lambda: bench_bare(args.ticks),
                                                        args.ticks, args.repeats)},
        "plant": {"us_per_tick": best_us_per_tick(lambda: bench_plant(args.ticks, duties),
                                                  args.ticks, args.repeats)},
    }
    add_ratios(rows, tick_s, {"ratio_to_bare": "bare pymunk"})
    print(f"4 robots + ball, {args.ticks} ticks of 20 ms, best of {args.repeats}, one core")
    print_table(rows, TIMING_COLUMNS)
    report_goal("plant", rows["plant"]["real_time_factor"], 300)
    write_json(args.json, rows)
    return rows


if __name__ == "__main__":
    cli.run(main)
