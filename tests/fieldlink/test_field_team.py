"""The field team server is the env's team server: same observations, same commands."""

import numpy as np
import pytest

from agents.baseline import BaselineTeam
from agents.team import TeamSpec
from fieldlink.field_team import FieldTeamServer
from teamserver.observation import OBS_INDEX
from ubot_env.referee import MatchRules
from ubot_env.soccer import UbotSoccer2v2

# What a field's team server cannot know without a referee box, and the env does.
REFEREE = [OBS_INDEX[name] for name in ("goals_for", "goals_against", "time_left",
                                        "since_restart")]


class NoLink:
    def write(self, data: bytes) -> None:
        raise AssertionError("the test's clients are the env's own")

    def read(self) -> bytes:
        return b""

    def ready(self) -> bool:
        return True


class NoVision:
    def poll(self):
        return []


class EnvClock:
    speed = 1.0

    def __init__(self, env: UbotSoccer2v2) -> None:
        self.env = env

    def now_ms(self) -> int:
        return self.env.arena.time_ms


def _env() -> UbotSoccer2v2:
    return UbotSoccer2v2(rules=MatchRules(duration_s=30.0, first_kickoff="blue"))


def test_same_observations_and_commands_as_the_env() -> None:
    seed = 4
    env_a, env_b = _env(), _env()
    server = FieldTeamServer("blue", [NoLink(), NoLink()], NoVision(), EnvClock(env_b),
                             field=env_b.field)
    # Its tracker watches env_b's vision; it drives env_b's own clients (their links).
    env_b.arena_listeners.append(lambda arena: arena.frame_listeners.append(
        server.tracker.on_frame))
    env_b.tick_listeners.append(lambda env: server.note_statuses())
    obs_a, _ = env_a.reset(seed=seed)  # blue kicks off: its attacker gets to the ball
    obs_b, _ = env_b.reset(seed=seed)
    server.clients = {agent: env_b.arena.clients[i] for i, agent in enumerate(server.agents)}
    server.state.attach(server.clients, forget=False)  # what it saw of env_b's warm-up stays
    policy_a, policy_b = BaselineTeam(), BaselineTeam()
    policy_a.reset(TeamSpec.of(env_a, "blue"), seed)
    policy_b.reset(TeamSpec("blue", server.agents, server.codec, server.field, 0.1), seed)
    kicks, farthest = 0, 0.0
    for _ in range(60):  # up to 6 s, or the first goal (the env then resets its tracker)
        seen = server.observations(env_b.arena.time_ms)
        for agent in server.agents:
            keep = np.ones(len(seen[agent]), bool)
            keep[REFEREE] = False
            np.testing.assert_array_equal(seen[agent][keep], obs_b[agent][keep])
        actions_a = policy_a.act({a: o for a, o in obs_a.items() if a.startswith("blue")})
        actions_b = policy_b.act(seen)
        for agent in server.agents:
            np.testing.assert_array_equal(actions_a[agent], actions_b[agent])
            kicks += actions_a[agent][3] > -1 / 3
        server.apply(actions_b)
        obs_a, *_, info_a = env_a.step(actions_a)
        obs_b, *_, info_b = env_b.step({})  # nothing through the env: the server did it
        np.testing.assert_array_equal(env_a.state(), env_b.state())
        farthest = max(farthest, float(np.hypot(*env_a.truth().ball[:2])))
        if any(e.kind == "goal" for e in info_a["blue_0"]["events"]):
            break
    assert kicks > 0  # the ball handling rules were exercised
    assert farthest > 0.5  # and the ball went somewhere


@pytest.mark.parametrize("bad", [{"yellow_0": np.zeros(6)}, {"blue_0": np.zeros(5)},
                                 {"blue_0": [0, 0, np.nan, 0, 0, 0]}])
def test_bad_actions_are_refused_and_change_nothing(bad) -> None:
    env = _env()
    env.reset(seed=0)
    server = FieldTeamServer("blue", [NoLink(), NoLink()], NoVision(), EnvClock(env))
    with pytest.raises(ValueError):
        server.apply({"blue_1": np.ones(6), **bad})
    assert all(c.target is None for c in server.clients.values())


def test_yellow_sees_the_field_in_its_own_frame() -> None:
    env = _env()
    env.reset(seed=0)
    server = FieldTeamServer("yellow", [NoLink(), NoLink()], NoVision(), EnvClock(env))
    assert server.agents == ("yellow_0", "yellow_1")
    server.apply({"yellow_0": env.encode_action("yellow_0", 1.0, 0.5, 0.0)})
    x, y, theta = server.clients["yellow_0"].target
    assert (x, y) == pytest.approx((-1.0, -0.5), abs=1e-6)  # the world turned by π
    assert abs(abs(theta) - np.pi) < 1e-6
