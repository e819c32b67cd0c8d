"""Benchmark the full 2v2 env against the bare physics, in one run on one core.

Prints env steps per second, µs per 20 ms tick and the real-time factor
(simulated seconds per wall second) of ``UbotSoccer2v2`` (four firmwares,
links, vision, referee, observations, rewards) with baseline, random and
still teams, beside bare ``Space.step`` and the plant measured in the same run.
The goal for now: the env with baseline actions at least 50× real time.

    python -m ubot_cli.bench_env [--seconds 60] [--repeats 3] [--json out/bench_env.json]
"""

from __future__ import annotations

from pathlib import Path

from agents.benchmark import bench_env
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
from ubot_env.vision import VISION_PROFILES

GOAL_REAL_TIME = 50.0


def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=cli.positive_float, default=60.0,
                        help="match time per repeat")
    parser.add_argument("--repeats", type=cli.positive_int, default=3,
                        help="best of this many repeats")
    parser.add_argument("--vision", default="ssl", choices=sorted(VISION_PROFILES))
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    check_json_output(parser, args.json)
    if args.seconds < 1.0:
        parser.error(f"--seconds: at least 1 s of match per repeat (got {args.seconds:g})")

    tick_ms = 20
    ticks = int(args.seconds * 1000 / tick_ms)
    duties = duty_table(ticks)
    bench_plant(50, duties)  # compile and warm up
    bench_env(2.0, "baseline", "baseline", 0, args.vision)
    rows: dict[str, dict] = {
        "bare pymunk": {"us_per_tick": best_us_per_tick(lambda: bench_bare(ticks), ticks,
                                                        args.repeats)},
        "plant": {"us_per_tick": best_us_per_tick(lambda: bench_plant(ticks, duties), ticks,
                                                  args.repeats)},
    }
    for blue, yellow in (("baseline", "baseline"), ("random", "random"), ("still", "still")):
        runs = [bench_env(args.seconds, blue, yellow, seed, args.vision)
                for seed in range(args.repeats)]
        wall, steps, _ = min(runs)
        rows[f"env, {blue} vs {yellow}"] = {"us_per_tick": wall / ticks * 1e6,
                                            "env_steps_per_s": steps / wall}
    add_ratios(rows, tick_ms / 1000.0, {"ratio_to_bare": "bare pymunk"})
    print(f"2v2, {args.seconds:.0f} s of match per run, best of {args.repeats}, one core, "
          f"{args.vision} vision")
    print_table(rows, (*TIMING_COLUMNS, ("env steps/s", "env_steps_per_s", ".0f")),
                name_width=26)
    report_goal("env with baseline actions",
                rows["env, baseline vs baseline"]["real_time_factor"], GOAL_REAL_TIME)
    write_json(args.json, rows)
    return rows


if __name__ == "__main__":
    cli.run(main)
