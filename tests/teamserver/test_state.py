"""TeamServerState: the one bookkeeping of the env's team servers and the field's."""

import numpy as np
import pytest

from fieldlink.field_team import FieldTeamServer
from teamserver.client import DEFAULT_LINK_LATENCY_MS
from teamserver.field import FieldLayout
from teamserver.observation import OBS_INDEX
from teamserver.state import AGENTS, TeamServerState, check_action
from ubot_env.link_params import LinkParams
from ubot_env.soccer import UbotSoccer2v2


class _NoVision:
    def poll(self):
        return []


class _Clock:
    speed = 1.0

    def now_ms(self) -> int:
        return 0


class _NoLink:
    def write(self, data: bytes) -> None:
        pass

    def read(self) -> bytes:
        return b""


BAD_ACTIONS = ["0.5", ["0.5"] * 6, [0.0] * 5, [float("nan")] + [0.0] * 5, [1j] * 6, None,
               {"x": 1.0}]


@pytest.mark.parametrize("action", BAD_ACTIONS, ids=repr)
def test_the_env_and_the_field_server_refuse_the_same_actions(action) -> None:
    env = UbotSoccer2v2()
    env.reset(seed=0)
    server = FieldTeamServer("blue", [_NoLink(), _NoLink()], _NoVision(), _Clock())
    with pytest.raises(ValueError, match="blue_0") as from_env:
        env.step({"blue_0": action})
    with pytest.raises(ValueError, match="blue_0") as from_field:
        server.apply({"blue_0": action})
    assert str(from_env.value) == str(from_field.value)


def test_good_actions_pass_as_float64() -> None:
    a = check_action("blue_0", [1, 0, True, 0.5, np.float32(-1), 0])
    assert a.dtype == np.float64 and a.tolist() == [1.0, 0.0, 1.0, 0.5, -1.0, 0.0]


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64, np.int8, np.int64,
                                   np.uint64, np.bool_])
def test_every_real_dtype_converts_without_overflow(dtype) -> None:
    info = np.finfo(dtype) if np.issubdtype(dtype, np.floating) else (
        np.iinfo(dtype) if np.issubdtype(dtype, np.integer) else None)
    top = info.max if info is not None else True
    a = check_action("blue_0", np.array([top, 0, 0, 0, 0, 0], dtype=dtype))
    assert a.dtype == np.float64 and a[0] == float(top)


def test_a_long_double_beyond_float64_is_refused_as_non_finite() -> None:
    # Beyond float64 where long double is wider (x86-64 Linux); where it is a float64, the
    # product is already inf: refused either way.
    with np.errstate(over="ignore"):
        big = np.longdouble(np.finfo(np.float64).max) * 4
    with pytest.raises(ValueError, match="blue_0: action has non-finite values in target_x"):
        check_action("blue_0", np.array([big, 0, 0, 0, 0, 0], dtype=np.longdouble))


def test_agents_are_checked_at_construction() -> None:
    TeamServerState(AGENTS, FieldLayout())
    for bad in [(), ("blue_0", "blue_0"), ("red_0",)]:
        with pytest.raises(ValueError, match="agents must be"):
            TeamServerState(bad, FieldLayout())


def test_unknown_agents_and_non_mappings_are_refused() -> None:
    state = TeamServerState(("yellow_0", "yellow_1"), FieldLayout())
    with pytest.raises(ValueError, match="unknown agent 'blue_0'"):
        state.check_actions({"blue_0": [0.0] * 6})
    with pytest.raises(TypeError, match="dict of agent"):
        state.check_actions([[0.0] * 6])


def test_the_field_default_latency_is_the_simulated_default_links() -> None:
    assert DEFAULT_LINK_LATENCY_MS == LinkParams().expected_latency_ms


def test_observations_of_some_agents_in_any_order_are_the_same_vectors() -> None:
    """The vectors are built for all agents asked for at once (one array, a row each):
    each is what it is alone, whichever others are asked for with it, and in which order,
    and writing into one leaves the others as they were."""
    env = UbotSoccer2v2()
    env.reset(seed=4)
    for _ in range(3):
        env.step({a: np.full(6, 0.3, np.float32) for a in env.agents})
    state, arena = env.team_server, env.arena
    args = (arena.time_ms, (1, 2), 0.7, 1.5)
    every = state.observations(*args)
    assert list(every) == list(AGENTS)
    for agents in (["yellow_1"], ["blue_1", "yellow_0"], list(reversed(AGENTS))):
        some = state.observations(*args, agents)
        assert list(some) == agents
        for agent in agents:
            np.testing.assert_array_equal(some[agent], every[agent])
            assert some[agent].dtype == np.float32 and some[agent].shape == every[agent].shape
    assert state.observations(*args, []) == {}
    with pytest.raises(KeyError, match="red_0"):
        state.observations(*args, ["red_0"])
    again = state.observations(*args)
    kept = again["blue_1"].copy()
    again["blue_0"][:] = 42.0
    np.testing.assert_array_equal(again["blue_1"], kept)
    # One agent's vector alone (build) is its row among several (build_many), and yellow's
    # is blue's turned by pi: the same robots' values, signed, goals swapped.
    builder = state.builder
    statuses = [((0.5 * k - 0.7, 0.2 * k - 0.3, 0.4 * k), k % 2 == 0, 0.02 * k)
                for k in range(4)]
    snap = builder.snapshot(statuses, state.tracker, arena.time_ms)
    blue0 = builder.build(1.0, 0, 1, (2, 3), snap, (1, 2), 0.7, 1.5)
    yellow0 = builder.build(-1.0, 2, 3, (0, 1), snap, (2, 1), 0.7, 1.5)
    pools = (builder.pool(1.0, snap, (1, 2), 0.7, 1.5)
             + builder.pool(-1.0, snap, (2, 1), 0.7, 1.5))
    half = len(pools) // 2
    picks = np.array([builder.picks(0, 1, (2, 3), 4),
                      [i + half for i in builder.picks(2, 3, (0, 1), 4)]])
    both = builder.build_many(pools, picks)
    np.testing.assert_array_equal(both[0], blue0)
    np.testing.assert_array_equal(both[1], yellow0)
    ix = OBS_INDEX
    for field in ("x", "y", "cos", "sin", "vx", "vy"):  # robot 0 is blue's self, yellow's opp0
        assert yellow0[ix[f"opp0_vision_{field}"]] == -blue0[ix[f"self_vision_{field}"]]
    assert yellow0[ix["opp0_vision_age"]] == blue0[ix["self_vision_age"]]
    assert (yellow0[ix["goals_for"]], yellow0[ix["goals_against"]]) == (2, 1)
    assert blue0[ix["self_status_x"]] == np.float32(-0.7)  # statuses[0]'s x, blue's frame
