"""The 2v2 env pickles and deep-copies, and the copy continues bit for bit (issue 20); its
flat infos are numbers at a fixed key set."""

import copy
import math
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

from controllers.param_checks import ParameterError
from ubot_env.infos import FLAT_INFO_KEYS, flat_info
from ubot_env.referee import MatchRules
from ubot_env.soccer import parallel_env


def _run(env, rng, steps, contacts=None):
    """Seeded random actions for ``steps`` steps (resetting at an episode's end): all outputs.

    ``contacts`` (a list) gets the number of touching pairs after each step."""
    out = []
    for _ in range(steps):
        actions = {a: rng.uniform(-1.0, 1.0, 6) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(actions)
        truth = env.truth()
        out.append((obs, rew, term, trunc, infos, env.state(), truth.robot_poses, truth.ball,
                    truth.encoders))
        if contacts is not None:
            pairs: list = []
            for body in env.arena.world.space.bodies:
                body.each_arbiter(pairs.append)
            contacts.append(len(pairs))
        if not env.agents:
            out.append(env.reset())
    return out


def _same(a, b) -> bool:
    """Bit for bit, output by output (arrays, floats, events)."""
    return len(a) == len(b) and all(
        len(x) == len(y)
        and all(pickle.dumps(u) == pickle.dumps(v) for u, v in zip(x, y, strict=True))
        for x, y in zip(a, b, strict=True))


def _env():
    # An 8 s match: the steps after the copy cross the episode's end and the next reset.
    env = parallel_env(rules=MatchRules(duration_s=8.0))
    env.reset(seed=5)
    _run(env, np.random.default_rng(1), 60)
    return env


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_copy_continues_bit_for_bit(how: str) -> None:
    env = _env()
    twin = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    contacts: list[int] = []
    ours = _run(env, np.random.default_rng(2), 40, contacts)
    theirs = _run(twin, np.random.default_rng(2), 40)
    assert any(len(step) == 2 for step in ours)  # a reset came after the copy
    assert sum(c > 0 for c in contacts) >= 3  # steps that end with something touching
    assert _same(ours, theirs)
    # The comparison can fail: other actions for the copy give other results.
    other = _run(copy.deepcopy(env), np.random.default_rng(3), 1)
    assert not _same(_run(env, np.random.default_rng(4), 1), other)


def test_a_copy_in_plain_python_continues_bit_for_bit() -> None:
    """The same in a plain-Python process (UBOT_PURE_PYTHON=1); this one runs whichever
    build it has, compiled where `make native` is current."""
    code = ("import sys; sys.path.insert(0, '.'); import tests.ubot_env.test_env_copy as t; "
            "t.test_a_copy_continues_bit_for_bit('pickle'); "
            "t.test_a_copy_continues_bit_for_bit('deepcopy'); "
            "import ubot_compiled; print(ubot_compiled.state().active)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "UBOT_PURE_PYTHON": "1"}, timeout=120,
                          cwd=os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split()[-1] == "False"


def test_flat_infos_are_numbers_at_a_fixed_key_set() -> None:
    env = parallel_env(info_format="flat", rules=MatchRules(duration_s=3.0))
    _, infos = env.reset(seed=0)
    rng = np.random.default_rng(0)
    seen = [infos]
    while env.agents:
        seen.append(env.step({a: rng.uniform(-1, 1, 6) for a in env.agents})[4])
        for agent, info in seen[-1].items():
            assert flat_info(env.rich_infos[agent]) == info  # the rich form stays at hand
    assert len(seen) == 31
    for infos in seen:
        assert sorted(infos) == sorted(env.possible_agents)
        for info in infos.values():
            assert tuple(info) == FLAT_INFO_KEYS
            assert all(type(v) in (int, float) and math.isfinite(v) for v in info.values())
    assert seen[0]["blue_0"]["events_kickoff"] == 1
    assert seen[-1]["blue_0"]["match_time_s"] == pytest.approx(3.0)


def test_rich_infos_stay_the_default_and_a_bad_format_is_refused() -> None:
    env = parallel_env()
    _, infos = env.reset(seed=0)
    assert set(infos["blue_0"]) == {"reward_terms", "events", "score", "match_time_s"}
    assert env.rich_infos is infos
    with pytest.raises(ParameterError, match="info_format"):
        parallel_env(info_format="nested")


def test_a_copied_arena_shares_one_clock_between_its_world_and_its_hals_and_links():
    """The HALs and link ends read the world's PlantClock: a copy's must be its own world's,
    or its firmwares would read the original's time."""
    from ubot_env.arena import Arena

    arena = Arena(2)
    arena.step(7)
    for twin in (copy.deepcopy(arena), pickle.loads(pickle.dumps(arena))):
        clock = twin.world.clock
        assert clock is not arena.world.clock and clock.time_ms == arena.world.time_ms
        assert all(hal._clock is clock for hal in twin.hals)
        assert all(client.transport._clock is clock for client in twin.clients)
        twin.step(3)
        assert clock.time_ms == twin.world.time_ms == arena.world.time_ms + 6
