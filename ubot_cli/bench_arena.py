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

import math
import time
from pathlib import Path

from ubot_cli import cli
from ubot_cli.bench_physics import KICKOFF, _duty_table, bench_bare, bench_plant
from ubot_cli.bench_table import (
    TIMING_COLUMNS,
    add_ratios,
    best_us_per_tick,
    check_json_output,
    print_table,
    report_goal,
    write_json,
)
from ubot_env.arena import Arena

TARGET_EVERY_TICKS = 5  # a strategy decision every 100 ms
KICK_EVERY_TICKS = 100  # each robot arms a kick-on-ball every 2 s, robots staggered
GOAL_RTF = 100

Target = tuple[float, float, float]


def target_table(ticks: int) -> list[list[Target]]:
    """One target per robot per decision. Robot ``i`` rounds a circle through the centre
    spot from its own quarter of the field at 0.5 rad/s (0.29 m/s), facing the way it goes,
    a quarter turn behind the one before: they crowd the ball, push it, now and then
    catch and kick it, and bump into each other."""
    cx, cy, w = 0.5, 0.3, 0.5  # m, m, rad/s
    radius, turn_s = math.hypot(cx, cy), 2 * math.pi / w
    rows = []
    for k in range(ticks // TARGET_EVERY_TICKS + 1):
        t = k * TARGET_EVERY_TICKS * 0.02
        row = []
        for i, (x0, y0, _) in enumerate(KICKOFF):
            ox, oy = math.copysign(cx, x0), math.copysign(cy, y0)
            # At the centre spot 1 s + (i + 1/2) quarter turns in.
            a = w * (t - 1.0 - (i + 0.5) * turn_s / 4) + math.atan2(-oy, -ox)
            row.append((ox + radius * math.cos(a), oy + radius * math.sin(a),
                        math.remainder(a + math.pi / 2, 2 * math.pi)))
        rows.append(row)
    return rows


def fresh_arena() -> Arena:
    arena = Arena(robots=4, vision="lab")
    arena.reset(seed=0, poses=KICKOFF, ball=(0.0, 0.0))
    for client in arena.clients:
        client.set_ball(dribbler=9)
    return arena


def bench_arena(ticks: int, targets: list[list[Target]]) -> float:
    """Seconds for ``ticks`` 20 ms ticks of the arena driven by the target table."""
    arena = fresh_arena()
    clients, step = arena.clients, arena.step
    substeps = arena.world.substeps_per_tick
    start = time.perf_counter()
    for t in range(ticks):
        if t % TARGET_EVERY_TICKS == 0:
            row = targets[t // TARGET_EVERY_TICKS]
            for client, target in zip(clients, row, strict=True):
                client.set_target(*target)
        if t % KICK_EVERY_TICKS == 0:
            clients[t // KICK_EVERY_TICKS % len(clients)].set_ball(kick="on_ball", kick_force=5)
        step(substeps)
    return time.perf_counter() - start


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
    duties = _duty_table(args.ticks)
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
