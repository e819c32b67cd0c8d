"""TeamServerState: the one bookkeeping of the env's team servers and the field's."""

import numpy as np
import pytest

from fieldlink.field_team import FieldTeamServer
from teamserver.client import DEFAULT_LINK_LATENCY_MS
from teamserver.field import FieldLayout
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
