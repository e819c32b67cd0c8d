"""Arenas in lockstep (ubot_env.lockstep) go bit for bit as they go alone, and the
benchmark of N matches in one process measures what it says (issue 23)."""

from __future__ import annotations

import numpy as np
import pytest

from ubot_env import drivetrain
from ubot_env.arena import Arena
from ubot_env.benchmark import ARENA_MODES, bench_arenas, fresh_arenas, target_table
from ubot_env.lockstep import LockstepArenas


def busy_arena(seed: int) -> Arena:
    arena = Arena(robots=4, vision="ssl")
    arena.reset(seed=seed)
    for i, client in enumerate(arena.clients):
        client.set_target(0.3 * i - 0.5, 0.2 * (seed % 3) - 0.2, 0.5 * i)
        client.set_ball(dribbler=9, kick="on_ball", kick_force=5)
    # robot 0 holds its place with the ball in its mouth: it kicks at once
    arena.clients[0].set_target(*arena.world.robot_pose(0))
    arena.world.set_ball(*arena.world.ball_at_mouth(0))
    return arena


def state(arena: Arena) -> tuple:
    world = arena.world
    return (world._bodies.tobytes(), world._encoders.tobytes(), world._wheel_s.tobytes(),
            world.time_ms, list(world.kicks), [fw.counters for fw in arena.firmwares],
            arena.latest_frame)


def test_arenas_in_lockstep_go_exactly_as_alone_through_a_reset() -> None:
    alone = [busy_arena(seed) for seed in (1, 2, 3)]
    together = [busy_arena(seed) for seed in (1, 2, 3)]
    lockstep = LockstepArenas(together)
    for arena in alone:
        arena.step(700)
    lockstep.step(700)
    assert [state(a) for a in alone] == [state(b) for b in together]
    # one arena reset mid-way (a kick-off), a new target for another
    for group in (alone, together):
        group[1].reset(seed=9, poses=[(-1.0, 0.3, 0.0), (-1.0, -0.3, 0.0), (1.0, 0.3, 3.1),
                                      (1.0, -0.3, 3.1)])
        group[2].clients[0].set_target(1.0, 0.5, -1.0)
    for arena in alone:
        arena.step(600)
    lockstep.step(600)
    assert [state(a) for a in alone] == [state(b) for b in together]
    assert lockstep.batched_substeps > 1200  # the plants did run in the one call
    assert sum(len(arena.world.kicks) for arena in together) > 0  # kicks were in it


def test_a_world_that_is_not_quiet_takes_its_python_path() -> None:
    alone, together = busy_arena(4), busy_arena(4)
    for arena in (alone, together):
        # a collision handler: its callbacks may queue work only Space.step does
        arena.world.space.on_collision(10, 11, begin=lambda arbiter, space, data: None)
    lockstep = LockstepArenas([together])
    alone.step(300)
    lockstep.step(300)
    assert state(alone) == state(together)
    assert lockstep.batched_substeps == 0 and lockstep.single_substeps == 300


def test_replaced_arrays_are_followed() -> None:
    alone, together = busy_arena(5), busy_arena(5)
    lockstep = LockstepArenas([together])
    alone.step(100)
    lockstep.step(100)
    for arena in (alone, together):
        arena.world.duties = arena.world.duties.copy()  # a new array: rows must follow it
    alone.step(200)
    lockstep.step(200)
    assert state(alone) == state(together)


def test_lockstep_refuses_what_it_cannot_step() -> None:
    with pytest.raises(ValueError, match="at least one arena"):
        LockstepArenas([])
    with pytest.raises(ValueError, match="float64"):
        drivetrain.many_row([np.zeros(3, dtype=np.float32)] * len(drivetrain.MANY_ARRAYS), 1)


@pytest.mark.parametrize("mode", ARENA_MODES)
def test_bench_arenas_times_each_way_and_leaves_the_worlds_as_they_were(mode) -> None:
    arenas = fresh_arenas(2)
    start = [arena.time_ms for arena in arenas]
    wall = bench_arenas(arenas, 10, target_table(10), mode)
    assert wall > 0
    assert [arena.time_ms for arena in arenas] == [t + 200 for t in start]
    assert all("step" not in vars(arena.world) for arena in arenas)
    moved = [float(np.abs(arena.world._bodies[:4, :]).sum()) for arena in arenas]
    assert all(np.isfinite(moved))
    with pytest.raises(ValueError, match="mode must be one of"):
        bench_arenas(arenas, 1, target_table(1), "sideways")
