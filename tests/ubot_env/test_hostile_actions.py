"""Hostile actions and calls: whatever a caller passes, a clear error or a documented clip.

The property: an action is taken if and only if it is six finite real numbers (float, int
or bool, as an array or a sequence); taken, it acts exactly as its float64 values clipped
to [-1, 1]; refused, ``step`` raises ``ValueError`` naming the agent, and the world and the
next observations are bit-identical to those of a twin env that never saw the call.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from teamserver.observation import ACTION_FIELDS
from ubot_env.referee import MatchRules
from ubot_env.soccer import AGENTS, UbotSoccer2v2
from ubot_env.world import WorldState

RULES = MatchRules(duration_s=3600.0, first_kickoff="blue")
REAL = (bool, int, float, np.bool_, np.integer, np.floating)


class Twins:
    """Two envs from one seed: ``hostile`` is offered every input, ``clean`` only what
    ``hostile`` took (clipped as documented); after each try both step alike."""

    def __init__(self) -> None:
        self.hostile = UbotSoccer2v2(rules=RULES)
        self.clean = UbotSoccer2v2(rules=RULES)
        self.rng = np.random.default_rng(7)
        for env in (self.hostile, self.clean):
            env.reset(seed=3)

    def good(self) -> dict[str, np.ndarray]:
        return {a: self.rng.uniform(-1, 1, 6) for a in AGENTS}

    def assert_same(self) -> None:
        h, c = self.hostile, self.clean
        np.testing.assert_array_equal(h.state(), c.state())
        for f in dataclasses.fields(WorldState):
            np.testing.assert_array_equal(getattr(h.truth(), f.name), getattr(c.truth(), f.name))
        assert [cl.target for cl in h.arena.clients] == [cl.target for cl in c.arena.clients]
        assert [cl.ball for cl in h.arena.clients] == [cl.ball for cl in c.arena.clients]

    def step_both(self, actions: dict) -> None:
        out_h = self.hostile.step(actions)
        out_c = self.clean.step(actions)
        for agent in AGENTS:
            np.testing.assert_array_equal(out_h[0][agent], out_c[0][agent])
        assert out_h[1] == out_c[1]
        self.assert_same()


@pytest.fixture(scope="module")
def twins() -> Twins:
    return Twins()


def six_finite_reals(action: Any) -> bool:
    """The oracle, written apart from the env's own check."""
    if isinstance(action, np.ndarray):
        if action.shape != (6,) or action.dtype.kind not in "biufO":
            return False
        items = action.tolist()
    elif isinstance(action, Sequence) and not isinstance(action, str | bytes):
        if len(action) != 6:
            return False
        items = list(action)
    else:
        return False
    for v in items:
        if not isinstance(v, REAL):
            return False
        try:
            if not math.isfinite(float(v)):
                return False
        except OverflowError:  # an int beyond float64
            return False
    return True


def as_clipped(action: Any) -> np.ndarray:
    return np.clip(np.array([float(v) for v in np.asarray(action, dtype=object).tolist()]),
                   -1.0, 1.0)


huge = st.sampled_from([1e308, -1e308, 1.7976931348623157e308, 1e30, -3.5, 2.0,
                        np.finfo(np.float32).max, 10**20, -(10**18), 10**400])
scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-(10**30), 10**30),
    st.booleans(), huge, st.none(), st.text(max_size=3), st.complex_numbers(max_magnitude=5),
    st.sampled_from([np.float16(0.5), np.float32(-7), np.int8(-1), np.uint64(2**64 - 1),
                     np.bool_(True), np.complex64(1j), np.datetime64("2015-01-01"), b"1"]),
)
lists = st.recursive(st.lists(scalars, min_size=0, max_size=8),
                     lambda inner: st.lists(inner, min_size=1, max_size=7), max_leaves=20)
any_dtype = st.one_of(hnp.boolean_dtypes(), hnp.integer_dtypes(), hnp.unsigned_integer_dtypes(),
                      hnp.floating_dtypes(), hnp.complex_number_dtypes(),
                      hnp.datetime64_dtypes(), hnp.timedelta64_dtypes(),
                      hnp.unicode_string_dtypes(max_len=3), hnp.byte_string_dtypes(max_len=3))
arrays = st.one_of(
    hnp.arrays(any_dtype, st.just((6,))),  # the right shape, any dtype and values
    hnp.arrays(any_dtype, hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=7)),
    hnp.arrays(np.float64, (6,), elements=st.floats(-1e308, 1e308)),  # finite, mostly big
    st.lists(scalars, min_size=6, max_size=6).map(lambda v: np.array(v, dtype=object)),
)
others = st.one_of(scalars, st.dictionaries(st.text(max_size=2), st.integers(), max_size=3),
                   st.sampled_from([set(), object(), range(6), "target_x", b"\x00" * 6]))
actions = st.one_of(arrays, lists, lists.map(tuple), others)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(action=actions, agent=st.sampled_from(AGENTS))
def test_an_action_is_taken_clipped_or_refused_naming_the_agent_and_changes_nothing(
        twins: Twins, action: Any, agent: str) -> None:
    if not twins.hostile.agents:
        for env in (twins.hostile, twins.clean):
            env.reset(seed=5)
    good = twins.good()
    offered = {**good, agent: action}
    if six_finite_reals(action):
        twins.hostile.step(offered)
        twins.clean.step({**good, agent: as_clipped(action)})
    else:
        with pytest.raises(ValueError, match=f"^{agent}: action"):
            twins.hostile.step(offered)
        twins.assert_same()  # nothing of the call reached the world, not even ``good``
    twins.step_both(twins.good())


@pytest.mark.parametrize(("field", "k"), [(name, k) for k, (name, _) in
                                          enumerate(ACTION_FIELDS)])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_value_names_the_agent_and_the_field(field: str, k: int, bad: float) -> None:
    env = UbotSoccer2v2(rules=RULES)
    env.reset(seed=0)
    action = np.zeros(6)
    action[k] = bad
    with pytest.raises(ValueError, match=f"^yellow_1: action has non-finite values in {field}"):
        env.step({"yellow_1": action})


def test_out_of_range_values_are_clipped_as_documented() -> None:
    big, clipped = UbotSoccer2v2(rules=RULES), UbotSoccer2v2(rules=RULES)
    for env in (big, clipped):
        env.reset(seed=1)
    wild = np.array([1e308, -1e300, 7.0, 2.5, -1e9, 3.0])
    for _ in range(10):
        obs_big = big.step({"blue_0": wild})[0]
        obs_clipped = clipped.step({"blue_0": np.clip(wild, -1, 1)})[0]
        np.testing.assert_array_equal(obs_big["blue_0"], obs_clipped["blue_0"])
    assert big.arena.clients[0].target == clipped.arena.clients[0].target
    assert "clipped" in UbotSoccer2v2.__doc__


def test_calls_out_of_turn_raise_and_leave_the_env_usable() -> None:
    env = UbotSoccer2v2(rules=MatchRules(duration_s=0.2))
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"blue_0": np.zeros(6)})  # before reset
    env.reset(seed=0)
    with pytest.raises(ValueError, match="unknown agent 0"):
        env.step({0: np.zeros(6)})
    with pytest.raises(ValueError, match="unknown agent None"):
        env.step({None: np.zeros(6)})
    with pytest.raises(TypeError, match="dict"):
        env.step(None)
    while env.agents:
        env.step({})
    state = env.state()
    for call in ({}, {"blue_0": np.zeros(6)}, {"red_9": "x"}):
        with pytest.raises(RuntimeError, match="ended"):
            env.step(call)  # after the end
    np.testing.assert_array_equal(env.state(), state)
    for options in ({"ball": (0.0, 0.0, 1.0)}, {"poses": [(0.0, 0.0, 0.0)]},
                    {"boot_offsets_ms": [3, 0, 0, 0]}):
        with pytest.raises(ValueError, match="ball|poses|boot offsets"):
            env.reset(seed=0, options=options)
        with pytest.raises(RuntimeError, match="reset"):
            env.step({})  # a failed reset starts no episode
    obs, _ = env.reset(seed=0)
    assert set(obs) == set(AGENTS) and env.agents == list(AGENTS)
