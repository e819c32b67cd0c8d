"""The benchmarks' rows of the world, timed: bare pymunk, the plant, the robots in the loop.

What ``ubot_cli.bench`` (``make bench``), ``ubot_cli.bench_physics`` and
``ubot_cli.bench_arena`` time; the rows with teams and training are in
:mod:`agents.benchmark`. Each ``bench_*`` returns wall seconds for its work; the tools
take the best of their repeats and print the table.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from ubot_env.arena import Arena
from ubot_env.world import World


def best_us_per_tick(run: Callable[[], float], ticks: int, repeats: int) -> float:
    """µs per tick of the fastest of ``repeats`` calls of ``run`` (which returns seconds)."""
    return min(run() for _ in range(repeats)) / ticks * 1e6


def add_ratios(rows: dict[str, dict], tick_s: float, references: dict[str, str]) -> None:
    """Give every row its real-time factor and, per ``references`` (column -> row name),
    its time as a multiple of that row's."""
    for row in rows.values():
        row["real_time_factor"] = tick_s / (row["us_per_tick"] * 1e-6)
        for column, name in references.items():
            row[column] = row["us_per_tick"] / rows[name]["us_per_tick"]


KICKOFF = [(-1.0, 0.4, 0.0), (-1.0, -0.4, 0.0), (1.0, 0.4, math.pi), (1.0, -0.4, math.pi)]


def fresh_world() -> World:
    world = World(robots=4)
    for i, pose in enumerate(KICKOFF):
        world.set_robot_pose(i, *pose)
    world.set_ball(0.0, 0.05, 0.5, 0.2)
    return world


def duty_table(ticks: int) -> list[list[tuple[float, float, float]]]:
    """Motor duties per tick and robot, precomputed so the timed loop only applies them."""
    return [
        [(0.6 * math.sin(0.05 * t + i), 0.6 * math.cos(0.031 * t + 2 * i), 0.4 * math.sin(0.02 * t))
         for i in range(4)]
        for t in range(ticks)
    ]


def bench_bare(ticks: int) -> float:
    """Seconds for ``ticks`` ticks of Space.step alone over the same bodies."""
    world = fresh_world()
    space, dt, n = world.space, world.dt, world.substeps_per_tick
    start = time.perf_counter()
    for _ in range(ticks):
        for _ in range(n):
            space.step(dt)
    return time.perf_counter() - start


def bench_plant(ticks: int, duties: list[list[tuple[float, float, float]]]) -> float:
    """Seconds for ``ticks`` ticks of the plant with all twelve motors driven."""
    world = fresh_world()
    set_duties, step = world.set_duties, world.step
    start = time.perf_counter()
    for t in range(ticks):
        row = duties[t]
        for i in range(4):
            d = row[i]
            set_duties(i, d[0], d[1], d[2])
        step()
    return time.perf_counter() - start


TARGET_EVERY_TICKS = 5  # a strategy decision every 100 ms


KICK_EVERY_TICKS = 100  # each robot arms a kick-on-ball every 2 s, robots staggered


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


def bench_reset(resets: int) -> float:
    """Mean wall seconds of ``UbotSoccer2v2.reset`` (a fresh world, the warm-up ticks)."""
    from ubot_env.soccer import UbotSoccer2v2

    env = UbotSoccer2v2()
    env.reset(seed=0)
    start = time.perf_counter()
    for seed in range(resets):
        env.reset(seed=seed)
    return (time.perf_counter() - start) / resets


ARENA_MODES = ("one after another", "lockstep", "no plant")


def fresh_arenas(n: int) -> list[Arena]:
    """``n`` busy arenas (``fresh_arena``), each with its own noise (seeds 0..n-1)."""
    arenas = [fresh_arena() for _ in range(n)]
    for seed, arena in enumerate(arenas):
        arena.reset(seed=seed, poses=KICKOFF, ball=(0.0, 0.0))
        for client in arena.clients:
            client.set_ball(dribbler=9)
    return arenas


def bench_arenas(arenas: list[Arena], ticks: int, targets: list[list[Target]], mode: str) -> float:
    """Seconds for ``ticks`` 20 ms ticks of every arena, all driven by the target table
    (``bench_arena``'s): stepped ``"one after another"`` (each ``Arena.step`` in turn), in
    ``"lockstep"`` (``ubot_env.lockstep``: their plants in one call per substep), or with
    ``"no plant"`` (each world's step only counts its substeps: what is left when the
    physics costs nothing, the bound on batching it). The arenas go on from where they are."""
    from ubot_env.lockstep import LockstepArenas

    if mode not in ARENA_MODES:
        raise ValueError(f"mode must be one of {ARENA_MODES} (got {mode!r})")
    substeps = arenas[0].world.substeps_per_tick
    worlds = [arena.world for arena in arenas]
    if mode == "no plant":
        for world in worlds:
            world.step = world.stepped  # an instance attribute: Arena.step reads world.step
    steps = ([LockstepArenas(arenas).step] if mode == "lockstep"
             else [arena.step for arena in arenas])
    clients = [arena.clients for arena in arenas]
    try:
        start = time.perf_counter()
        for t in range(ticks):
            if t % TARGET_EVERY_TICKS == 0:
                row = targets[t // TARGET_EVERY_TICKS]
                for own in clients:
                    for client, target in zip(own, row, strict=True):
                        client.set_target(*target)
            if t % KICK_EVERY_TICKS == 0:
                for own in clients:
                    own[t // KICK_EVERY_TICKS % len(own)].set_ball(kick="on_ball", kick_force=5)
            for step in steps:
                step(substeps)
        return time.perf_counter() - start
    finally:
        for world in worlds:
            world.__dict__.pop("step", None)
