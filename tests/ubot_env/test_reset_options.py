"""Nonsense the env and its rules used to take silently (issue 19): unknown reset options,
robots or the ball outside the walls, robots on top of each other, non-boolean flags."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.param_checks import ParameterError
from ubot_env.referee import MatchRules
from ubot_env.single_agent import UbotSoccerSingle
from ubot_env.soccer import UbotSoccer2v2

GOOD = [(-1.0, 0.5, 0.0), (-2.0, 0.0, 0.0), (1.0, 0.0, np.pi), (2.0, -0.5, np.pi)]


@pytest.fixture(scope="module")
def env():
    return UbotSoccer2v2(rules=MatchRules(duration_s=0.2))


def _with(i: int, pose) -> list:
    poses = list(GOOD)
    poses[i] = pose
    return poses


BAD_OPTIONS = [
    ({"pose": GOOD}, ["unknown 'pose'", "poses, ball, boot_offsets_ms"]),
    ({"ball": (0, 0), "seed": 3}, ["unknown 'seed'"]),
    ([("poses", GOOD)], ["must be a dict"]),
    ({"poses": GOOD[:3]}, ["need 4 poses"]),
    ({"poses": _with(1, (-1.0, 0.5))}, ["blue_1", "three finite numbers"]),
    ({"poses": _with(2, (1.0, float("nan"), 0.0))}, ["yellow_0", "finite"]),
    ({"poses": _with(3, ("1", 0.0, 0.0))}, ["yellow_1", "finite numbers"]),
    ({"poses": _with(0, (5.0, 0.0, 0.0))}, ["blue_0", "inside the walls"]),
    ({"poses": _with(3, (0.0, -2.7, 0.0))}, ["yellow_1", "inside the walls"]),
    ({"poses": _with(1, (-1.05, 0.5, 0.0))}, ["blue_0 and blue_1 overlap"]),
    ({"ball": (0.0, 9.0)}, ["'ball'", "inside the walls"]),
    ({"ball": (0.0, 0.0, 1.0)}, ["'ball'", "(x, y) or (x, y, vx, vy)"]),
    ({"ball": "centre"}, ["'ball'"]),
    ({"ball": (0.0, float("inf"))}, ["'ball'", "finite"]),
]


@pytest.mark.parametrize(("options", "words"), BAD_OPTIONS,
                         ids=[str(i) for i in range(len(BAD_OPTIONS))])
def test_reset_refuses_bad_options_naming_them(env, options, words) -> None:
    with pytest.raises(ParameterError) as raised:
        env.reset(seed=0, options=options)
    for word in words:
        assert word in str(raised.value)
    assert env.agents == []  # a failed reset starts no episode


def test_good_options_still_place_robots_and_ball(env) -> None:
    obs, _ = env.reset(seed=0, options={"poses": GOOD, "ball": (0.5, 0.2, 0.0, 0.0)})
    assert env.agents and set(obs) == {"blue_0", "blue_1", "yellow_0", "yellow_1"}
    np.testing.assert_allclose(env.arena.world.robot_poses()[0, :2], GOOD[0][:2], atol=0.02)
    env.reset(seed=0, options=None)  # no options: the kick-off formation
    env.reset(seed=0, options={"options": 1})  # PettingZoo's parallel_api_test probe


def test_the_single_agent_view_checks_the_same_options() -> None:
    single = UbotSoccerSingle(rules=MatchRules(duration_s=0.2))
    with pytest.raises(ParameterError, match="unknown 'bal'"):
        single.reset(seed=0, options={"bal": (0.0, 0.0)})


BAD_RULES = [
    ({"goal_ends_episode": "yes"}, "goal_ends_episode must be True or False"),
    ({"goal_ends_episode": 1}, "goal_ends_episode must be True or False"),
    ({"goal_limit": True}, "goal_limit must be a number, not a boolean"),
    ({"duration_s": True}, "duration_s must be a number, not a boolean"),
    ({"stuck_time_s": False}, "stuck_time_s must be a number, not a boolean"),
    ({"formation_jitter": True}, "formation_jitter must be a number"),
    ({"kicking_formation": ((-0.25, 0.0, "0"), (-1.6, 0.6, 0.0))}, "kicking_formation"),
    ({"defending_formation": "left"}, "defending_formation"),
]


@pytest.mark.parametrize(("fields", "words"), BAD_RULES,
                         ids=[str(i) for i in range(len(BAD_RULES))])
def test_match_rules_refuse_non_boolean_flags_and_boolean_numbers(fields, words) -> None:
    with pytest.raises(ParameterError, match=words):
        MatchRules(**fields)
    MatchRules(goal_ends_episode=True, goal_limit=2, stuck_time_s=None)  # still fine


@pytest.mark.parametrize("ppm", [0, -3.0, float("nan"), "80", True])
def test_the_env_refuses_an_impossible_render_scale(ppm) -> None:
    with pytest.raises(ParameterError, match="pixels_per_metre"):
        UbotSoccer2v2(pixels_per_metre=ppm)
