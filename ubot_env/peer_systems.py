"""The systems that ``ubot_cli.bench_peers`` times side by side, each stepped with random
actions: the 2v2 env, bare pymunk, and the peers, VMAS football and rSoccer VSS-v0.

A peer may live in a venv of its own (rSoccer needs gym 0.26 and protobuf 3.20), so this
module also runs under the peer's interpreter as a worker (:func:`serve`), started by
:mod:`ubot_env.peer_benchmark`. It therefore imports only the standard library at the top,
uses no dataclass (it is run with ``runpy.run_path``, outside any package), and each
system imports its own simulator when it is made: under rSoccer's interpreter, nothing of
ours but this file is imported.

A system is made once, warmed up by the caller, then asked for ``run(steps)`` again and
again: the wall seconds of that many steps. Actions are drawn before the clock starts and
an episode's end is reset with the clock stopped, so what is timed is the step alone, the
same way for every system.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable

perf_counter = time.perf_counter


class System:
    """A made system: ``step_s`` simulated seconds per step, ``version`` of what it runs,
    ``run(steps)`` wall seconds for that many steps."""

    def __init__(self, step_s: float, version: str, run: Callable[[int], float]) -> None:
        self.step_s = step_s
        self.version = version
        self.run = run


def pin_to_core(core: int | None) -> None:
    """This process on one core, where the OS allows it (Linux), and one thread for the
    maths libraries that read these variables when they load."""
    for variable in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(variable, "1")
    if core is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {core})


def _version(distribution: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"{distribution} {version(distribution)}"
    except PackageNotFoundError:
        return f"{distribution} (source tree)"


def ubot_2v2(seed: int) -> System:
    """``UbotSoccer2v2.step`` (one decision, 5 ticks of 20 ms): physics, four firmwares,
    links, vision, referee, observations, rewards; uniform random actions for all four."""
    import numpy as np

    from ubot_env.soccer import UbotSoccer2v2

    env = UbotSoccer2v2()
    env.reset(seed=seed)
    agents = list(env.agents)
    space = env.action_space(agents[0])
    rng = np.random.default_rng(seed)

    def run(steps: int) -> float:
        actions = [{agent: rng.uniform(space.low, space.high).astype(space.dtype)
                    for agent in agents} for _ in range(steps)]
        step, first = env.step, agents[0]
        wall, start = 0.0, perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = step(action)
            if terminated[first] or truncated[first]:  # all four end together
                wall += perf_counter() - start
                env.reset()
                start = perf_counter()
        return wall + perf_counter() - start

    return System(env.decision_ms / 1000.0, _version("ubot-soccer"), run)


BARE_MATCH_TICKS = 1500  # 30 s of 20 ms ticks: a fresh world then, as ubot_cli.bench's row


def bare_pymunk(seed: int) -> System:
    """``Space.step`` alone over the plant's bodies (4 robots and the ball), one 20 ms tick
    of 2 ms substeps a step: ``ubot_cli.bench``'s "bare pymunk" row."""
    from ubot_env.benchmark import fresh_world

    world = fresh_world()

    def run(steps: int) -> float:
        wall = 0.0
        while steps > 0:
            ticks, steps = min(steps, BARE_MATCH_TICKS), steps - BARE_MATCH_TICKS
            space = fresh_world().space
            dt, n = world.dt, world.substeps_per_tick
            start = perf_counter()
            for _ in range(ticks):
                for _ in range(n):
                    space.step(dt)
            wall += perf_counter() - start
        return wall

    return System(world.dt * world.substeps_per_tick, _version("pymunk"), run)


def vmas_football(seed: int) -> System:
    """VMAS football, 2 blue and 2 red agents (none scripted), one env on the CPU, one
    torch thread; one step is 0.1 s."""
    import torch
    import vmas

    torch.set_num_threads(1)
    env = vmas.make_env("football", num_envs=1, device="cpu", continuous_actions=True,
                        seed=seed, n_blue_agents=2, n_red_agents=2, ai_red_agents=False)
    env.reset()
    spaces = list(env.action_space)
    bounds = [(torch.as_tensor(s.low), torch.as_tensor(s.high)) for s in spaces]
    generator = torch.Generator().manual_seed(seed)

    def run(steps: int) -> float:
        actions = [[low + (high - low) * torch.rand((1, *low.shape), generator=generator)
                    for low, high in bounds] for _ in range(steps)]
        step = env.step
        wall, start = 0.0, perf_counter()
        for action in actions:
            _, _, dones, _ = step(action)
            if dones.any():
                wall += perf_counter() - start
                env.reset()
                start = perf_counter()
        return wall + perf_counter() - start

    return System(float(env.world.dt), _version("vmas"), run)


def rsoccer_vss(seed: int) -> System:
    """rSoccer's VSS-v0 (gym 0.26, the old step API through gym's compatibility wrapper):
    3v3 on a 1.5 × 1.3 m field, one robot driven by the actions, five by noise; one step is
    5 ODE substeps of 5 ms."""
    import gym
    import rsoccer_gym  # noqa: F401  (registers VSS-v0)

    # gym's checker crashes on numpy 2; a seed at reset would call VSSEnv.seed, which
    # rSoccer does not have, so the actions' space is seeded instead
    env = gym.make("VSS-v0", apply_api_compatibility=True, disable_env_checker=True)
    env.reset()
    env.action_space.seed(seed)
    # gym's compatibility wrapper is the unwrapped env; rSoccer's own is inside it. Its
    # time_step (0.025 s in VSS-v0) is read, never assumed: a peer that changed its step
    # must not be timed against the old one
    inner = getattr(env.unwrapped, "env", env.unwrapped)
    step_s = float(inner.time_step)

    def run(steps: int) -> float:
        actions = [env.action_space.sample() for _ in range(steps)]
        step = env.step
        wall, start = 0.0, perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = step(action)
            if terminated or truncated:
                wall += perf_counter() - start
                env.reset()
                start = perf_counter()
        return wall + perf_counter() - start

    return System(step_s, _version("rsoccer-gym"), run)


MAKERS: dict[str, Callable[[int], System]] = {
    "ubot": ubot_2v2, "pymunk": bare_pymunk, "vmas": vmas_football, "rsoccer": rsoccer_vss}


def serve(argv: list[str]) -> None:
    """The worker: ``SYSTEM SEED CORE`` (CORE ``-`` for none). It pins itself, makes the
    system and answers on its stdout, one JSON line each: first ``{"step_s", "version",
    "cores"}`` (the cores it runs on) or ``{"error"}``, then ``{"wall_s"}`` for every
    ``{"steps": n}`` line on its stdin, until stdin closes. Whatever the simulator prints
    goes to stderr."""
    channel = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    name, seed, core = argv
    pin_to_core(None if core == "-" else int(core))
    try:
        system = MAKERS[name](int(seed))
    except Exception as error:  # the driver reports it as a peer it could not make
        why = (f"{error.name} is not installed there" if isinstance(error, ModuleNotFoundError)
               else f"{type(error).__name__}: {error}")
        channel.write(json.dumps({"error": why}) + "\n")
        return
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    channel.write(json.dumps({"step_s": system.step_s, "version": system.version,
                              "cores": cores}) + "\n")
    for line in sys.stdin:
        wall = system.run(int(json.loads(line)["steps"]))
        channel.write(json.dumps({"wall_s": wall}) + "\n")
