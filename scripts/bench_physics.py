"""Benchmark the plant: four U-bots and a ball with motors driven, against bare pymunk.

Prints, from one run, microseconds per 20 ms tick and the real-time factor of
(a) ``Space.step`` alone over the same bodies and (b) the whole plant (wheel
kernel, bulk force writes and reads, pymunk), and their ratio. The goal for
the plant is at least 300× real time on one core.

    python -m scripts.bench_physics [--ticks 5000] [--repeats 5] [--json out/bench.json]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from ubot_env.world import World

KICKOFF = [(-1.0, 0.4, 0.0), (-1.0, -0.4, 0.0), (1.0, 0.4, math.pi), (1.0, -0.4, math.pi)]


def _fresh_world() -> World:
    world = World(robots=4)
    for i, pose in enumerate(KICKOFF):
        world.set_robot_pose(i, *pose)
    world.set_ball(0.0, 0.05, 0.5, 0.2)
    return world


def _duty_table(ticks: int) -> list[list[tuple[float, float, float]]]:
    """Motor duties per tick and robot, precomputed so the timed loop only applies them."""
    return [
        [(0.6 * math.sin(0.05 * t + i), 0.6 * math.cos(0.031 * t + 2 * i), 0.4 * math.sin(0.02 * t))
         for i in range(4)]
        for t in range(ticks)
    ]


def bench_bare(ticks: int) -> float:
    """Seconds for ``ticks`` ticks of Space.step alone over the same bodies."""
    world = _fresh_world()
    space, dt, n = world.space, world.dt, world.substeps_per_tick
    start = time.perf_counter()
    for _ in range(ticks):
        for _ in range(n):
            space.step(dt)
    return time.perf_counter() - start


def bench_plant(ticks: int, duties: list[list[tuple[float, float, float]]]) -> float:
    """Seconds for ``ticks`` ticks of the plant with all twelve motors driven."""
    world = _fresh_world()
    set_duties, step = world.set_duties, world.step
    start = time.perf_counter()
    for t in range(ticks):
        row = duties[t]
        for i in range(4):
            d = row[i]
            set_duties(i, d[0], d[1], d[2])
        step()
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=5000, help="20 ms ticks per repeat")
    parser.add_argument("--repeats", type=int, default=5, help="best of this many repeats")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)

    duties = _duty_table(args.ticks)
    bench_plant(50, duties)  # compile and warm up
    tick_s = World(robots=0).params.timing.tick_ms / 1000.0
    rows = {}
    for name, fn in (("bare pymunk", lambda: bench_bare(args.ticks)),
                     ("plant", lambda: bench_plant(args.ticks, duties))):
        best = min(fn() for _ in range(args.repeats))
        us = best / args.ticks * 1e6
        rows[name] = {"us_per_tick": us, "real_time_factor": tick_s / (us * 1e-6)}
    bare = rows["bare pymunk"]["us_per_tick"]
    for row in rows.values():
        row["ratio_to_bare"] = row["us_per_tick"] / bare

    print(f"4 robots + ball, {args.ticks} ticks of 20 ms, best of {args.repeats}, one core")
    print(f"{'':<12} {'µs/tick':>9} {'× real time':>12} {'× bare':>8}")
    for name, row in rows.items():
        print(f"{name:<12} {row['us_per_tick']:9.1f} {row['real_time_factor']:12.0f} "
              f"{row['ratio_to_bare']:8.2f}")
    goal = rows["plant"]["real_time_factor"] >= 300
    print(f"goal: plant ≥ 300× real time — {'met' if goal else 'NOT met'}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))
    return rows


if __name__ == "__main__":
    main()
