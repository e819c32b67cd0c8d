"""UbotSoccer2v2: the official API checkers, spaces, seeding, rules, rewards, render, bad input."""

import dataclasses
import math
import os

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import ubot_env  # noqa: F401 - registers the gymnasium ids
from ubot_env.referee import MatchRules
from ubot_env.rewards import REWARD_TERMS, RewardWeights
from ubot_env.soccer import AGENTS, UbotSoccer2v2, env, parallel_env

SHORT = MatchRules(duration_s=4.0)


def hold(env_: UbotSoccer2v2) -> dict[str, np.ndarray]:
    """Actions that send every robot to where it stands (its own status pose)."""
    out = {}
    for agent in env_.agents:
        i = AGENTS.index(agent)
        st = env_.arena.clients[i].status
        team = agent.split("_")[0]
        s = 1.0 if team == "blue" else -1.0
        out[agent] = env_.encode_action(agent, s * st.x, s * st.y,
                                        st.theta + (0.0 if s > 0 else math.pi))
    return out


# --- the official checkers -------------------------------------------------------------------
def test_parallel_api() -> None:
    parallel_api_test(UbotSoccer2v2(rules=SHORT), num_cycles=100)


def test_parallel_seed() -> None:
    parallel_seed_test(lambda: UbotSoccer2v2(rules=SHORT), num_cycles=30)


def test_aec_form_passes_the_aec_api_test() -> None:
    api_test(env(rules=SHORT), num_cycles=30)


def test_parallel_env_factory_builds_the_env() -> None:
    assert isinstance(parallel_env(), UbotSoccer2v2)


@pytest.mark.parametrize("env_id", ["UbotSoccerSingle-v0", "UbotSoccerScore-v0"])
def test_gymnasium_single_agent_views_pass_check_env(env_id: str) -> None:
    single = gymnasium.make(env_id, rules=SHORT)
    check_env(single.unwrapped)
    obs, _ = single.reset(seed=3)
    assert single.observation_space.contains(obs)


def test_single_agent_view_plays_the_others_with_the_given_policy() -> None:
    calls = []

    def others(observations):
        calls.append(sorted(observations))
        return {a: np.zeros(6, np.float32) for a in observations}

    single = gymnasium.make("UbotSoccerSingle-v0", agent="yellow_1", others=others, rules=SHORT)
    single.reset(seed=0)
    single.step(single.action_space.sample())
    assert calls == [["blue_0", "blue_1", "yellow_0"]]


def test_score_view_ends_the_episode_at_the_first_goal() -> None:
    single = gymnasium.make("UbotSoccerScore-v0")
    single.reset(seed=0, options={"ball": (2.9, 0.0, 3.0, 0.0)})
    _, reward, terminated, truncated, info = single.step(np.zeros(6, np.float32))
    assert terminated and not truncated and info["score"] == (1, 0)
    assert info["reward_terms"]["goal"] == 1.0 and reward > 5


# --- spaces, seeding, the truth --------------------------------------------------------------
def test_observations_and_state_stay_in_their_spaces_under_random_play() -> None:
    e = UbotSoccer2v2(rules=MatchRules(duration_s=6.0))
    obs, _ = e.reset(seed=1)
    for agent in AGENTS:
        e.action_space(agent).seed(7)
    while e.agents:
        for agent, o in obs.items():
            assert e.observation_space(agent).contains(o), agent
        assert e.state_space.contains(e.state())
        obs, *_ = e.step({a: e.action_space(a).sample() for a in e.agents})


def test_one_seed_replays_an_episode_exactly_and_another_seed_differs() -> None:
    def run(seed: int) -> list[np.ndarray]:
        e = UbotSoccer2v2(rules=SHORT, vision="lab")
        obs, _ = e.reset(seed=seed)
        rng = np.random.default_rng(0)
        out = [np.concatenate(list(obs.values()))]
        while e.agents:
            obs, *_ = e.step({a: rng.uniform(-1, 1, 6) for a in e.agents})
            if obs:
                out.append(np.concatenate(list(obs.values())))
        return out

    a, b, c = run(5), run(5), run(6)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=False))


def test_reset_with_the_same_seed_on_the_same_env_replays_too() -> None:
    e = UbotSoccer2v2(rules=SHORT)
    act = {a: np.full(6, 0.4, np.float32) for a in AGENTS}
    first = [e.reset(seed=2)[0], e.step(act)[0]]
    second = [e.reset(seed=2)[0], e.step(act)[0]]
    for x, y in zip(first, second, strict=True):
        assert all(np.array_equal(x[a], y[a]) for a in AGENTS)


def test_observations_do_not_change_when_only_hidden_truth_changes() -> None:
    """Teleporting the ball is invisible until a vision frame of it arrives (lab: ≥ 0.5 s)."""
    def env_after(teleport: bool) -> UbotSoccer2v2:
        e = UbotSoccer2v2(rules=SHORT, vision="lab")
        e.reset(seed=4, options={"ball": (0.0, 1.5)})
        e.step({})
        if teleport:
            e.arena.world.set_ball(0.3, 1.2)
        return e

    plain, moved = env_after(False), env_after(True)
    for _ in range(3):  # 300 ms: no frame captured after the teleport has arrived yet
        a, *_ = plain.step({})
        b, *_ = moved.step({})
        assert all(np.array_equal(a[k], b[k]) for k in AGENTS)
        assert not np.array_equal(plain.state(), moved.state())
    for _ in range(10):  # by 1.3 s it has
        a, *_ = plain.step({})
        b, *_ = moved.step({})
    assert not np.array_equal(a["blue_0"], b["blue_0"])


def test_observation_is_in_the_team_frame() -> None:
    e = UbotSoccer2v2(rules=SHORT, vision="ideal")
    obs, _ = e.reset(seed=0, options={"poses": [(-1.0, 0.5, 0.0), (-2.0, 0.0, 0.0),
                                                (1.0, -0.5, math.pi), (2.0, 0.0, math.pi)],
                                      "ball": (0.5, 0.2)})
    obs, *_ = e.step({})
    from teamserver.observation import decode_observation

    blue, yellow = decode_observation(obs["blue_0"]), decode_observation(obs["yellow_0"])
    # Each stands 1 m behind the centre, facing its opponent's goal, in its own frame.
    for seen in (blue, yellow):
        assert (seen.me.x, seen.me.y) == pytest.approx((-1.0, 0.5), abs=0.01)
        assert math.cos(seen.me.theta) == pytest.approx(1.0, abs=1e-3)
    assert (blue.ball.x, blue.ball.y) == pytest.approx((0.5, 0.2), abs=0.01)
    assert (yellow.ball.x, yellow.ball.y) == pytest.approx((-0.5, -0.2), abs=0.01)


# --- the rules in the env --------------------------------------------------------------------
def test_a_goal_scores_rewards_and_restarts_from_a_kickoff() -> None:
    e = UbotSoccer2v2(rules=MatchRules(duration_s=10.0, formation_jitter=0.0))
    e.reset(seed=0, options={"ball": (-2.8, 0.1, -3.0, 0.0)})
    obs, rewards, term, trunc, infos = e.step({})
    assert e.score == (0, 1) and not any(term.values()) and not any(trunc.values())
    kinds = [ev.kind for ev in infos["blue_0"]["events"]]
    assert kinds == ["goal", "kickoff"]
    assert infos["yellow_0"]["reward_terms"]["goal"] == 1.0
    assert infos["blue_1"]["reward_terms"]["goal"] == -1.0
    assert rewards["yellow_1"] > 5 > -5 > rewards["blue_0"]
    # Blue conceded, so blue kicks off: its first robot stands behind the ball on the spot.
    assert e.state()[-7] == pytest.approx(0.0, abs=1e-3)  # ball x
    assert e.arena.world.robot_pose(0)[0] == pytest.approx(-0.25, abs=1e-3)
    # The goal fell late in the step, yet every robot has reported from its new place, and
    # the referee box says play has just restarted.
    from teamserver.observation import OBS_INDEX

    for agent in AGENTS:
        assert obs[agent][OBS_INDEX["self_status_age"]] < 0.1
        assert obs[agent][OBS_INDEX["since_restart"]] < 0.1


def test_goal_ends_the_episode_when_the_rules_say_so() -> None:
    e = UbotSoccer2v2(rules=MatchRules(goal_ends_episode=True))
    e.reset(seed=0, options={"ball": (2.8, 0.0, 3.0, 0.0)})
    _, _, term, trunc, _ = e.step({})
    assert all(term.values()) and not any(trunc.values()) and e.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        e.step({})


def test_time_limit_truncates() -> None:
    e = UbotSoccer2v2(rules=MatchRules(duration_s=1.0))
    e.reset(seed=0)
    for k in range(10):
        _, _, term, trunc, infos = e.step({})
        assert all(trunc.values()) == (k == 9) and not any(term.values())
    assert infos["blue_0"]["match_time_s"] == pytest.approx(1.0) and e.agents == []


def test_ball_out_is_put_back_inside() -> None:
    e = UbotSoccer2v2(rules=SHORT)
    e.reset(seed=0, options={"ball": (1.0, 1.9, 0.0, 2.0)})
    events = []
    for _ in range(5):
        events += e.step({})[4]["blue_0"]["events"]
    assert [ev.kind for ev in events] == ["ball_out"]
    assert abs(e.arena.world.ball_state()[1]) <= e.field.half_width


# --- actions ------------------------------------------------------------------------------
def test_a_target_moves_the_robot_there() -> None:
    e = UbotSoccer2v2(rules=SHORT, vision="ssl")
    e.reset(seed=0, options={"poses": [(-1.0, 0.0, 0.0), (-2.0, 0.5, 0.0),
                                       (1.0, 0.0, math.pi), (2.0, 0.5, math.pi)]})
    act = {"blue_0": e.encode_action("blue_0", -1.0, 1.0, 1.0),
           "yellow_0": e.encode_action("yellow_0", -1.0, 1.0, 1.0)}
    for _ in range(25):
        e.step(act)
    x, y, theta = e.arena.world.robot_pose(0)
    assert math.hypot(x + 1.0, y - 1.0) < 0.05 and abs(theta - 1.0) < 0.05
    x, y, theta = e.arena.world.robot_pose(2)  # yellow's frame is turned by π
    assert math.hypot(x - 1.0, y + 1.0) < 0.05 and abs(math.remainder(theta - 1.0 - math.pi,
                                                                        2 * math.pi)) < 0.05


def test_relative_targets_are_offsets_from_the_robots_own_pose() -> None:
    e = UbotSoccer2v2(rules=SHORT, relative_targets=True, relative_reach=1.0)
    e.reset(seed=0, options={"poses": [(-1.0, 0.0, 0.0), (-2.0, 0.5, 0.0),
                                       (1.0, 0.0, math.pi), (2.0, 0.5, math.pi)]})
    zero = np.zeros(6, np.float32)
    forward = zero.copy()
    forward[0] = 0.5  # 0.5 m ahead in the team frame
    e.step({"blue_0": forward, "blue_1": zero})
    for _ in range(20):
        e.step({"blue_1": zero})
    assert e.arena.world.robot_pose(0)[0] == pytest.approx(-0.5, abs=0.05)
    assert e.arena.world.robot_pose(1)[:2] == pytest.approx((-2.0, 0.5), abs=0.03)


def test_each_team_may_read_its_actions_its_own_way() -> None:
    # Blue's targets are offsets (reach 1 m), yellow's absolute: the same kind of numbers,
    # read two ways in one match.
    e = UbotSoccer2v2(rules=SHORT, relative_targets={"blue": True, "yellow": False},
                      relative_reach={"blue": 1.0, "yellow": 1.0})
    assert e.codec_of("blue").relative and not e.codec_of("yellow").relative
    with pytest.raises(ValueError, match="codec_of"):
        e.codec  # noqa: B018 - there is no one codec for both teams
    e.reset(seed=0, options={"poses": [(-1.0, 0.0, 0.0), (-2.0, 0.5, 0.0),
                                       (1.0, 0.0, math.pi), (2.0, 0.5, math.pi)]})
    forward = np.zeros(6, np.float32)
    forward[0] = 0.5  # blue: 0.5 m ahead of itself
    to_centre = e.encode_action("yellow_0", -0.5, 0.0, 0.0)  # yellow's frame: world (0.5, 0)
    assert to_centre[0] == pytest.approx(-0.5 / e.field.half_length)
    e.step({"blue_0": forward, "yellow_0": to_centre})
    for _ in range(20):
        e.step({})
    assert e.arena.world.robot_pose(0)[0] == pytest.approx(-0.5, abs=0.05)
    assert e.arena.world.robot_pose(2)[:2] == pytest.approx((0.5, 0.0), abs=0.05)
    # changed between matches, a codec is checked, and used from then on
    e.set_codec("yellow", True, 1.0)
    assert e.codec == e.codec_of("yellow") == e.codec_of("blue")
    with pytest.raises(ValueError, match="relative_targets"):
        e.set_codec("yellow", "yes")
    assert e.codec_of("yellow").relative
    with pytest.raises(ValueError, match="exactly"):
        UbotSoccer2v2(relative_targets={"blue": True})


def test_kick_now_kicks_a_ball_in_the_mouth_once_per_request() -> None:
    e = UbotSoccer2v2(rules=SHORT, vision="ssl")
    poses = [(-1.0, 0.0, 0.0), (-2.0, 0.5, 0.0), (1.0, 1.0, math.pi), (2.0, 0.5, math.pi)]
    e.reset(seed=0, options={"poses": poses, "ball": (-1.0 + 0.08 + 0.0215 + 0.002, 0.0)})
    kick = e.encode_action("blue_0", -1.0, 0.0, 0.0, kick="now", kick_force=9)
    e.step({"blue_0": kick})
    e.step({})
    e.step({})
    assert len(e.arena.world.kicks) == 1
    assert e.arena.world.ball_state()[2] > 2.0


def test_kick_on_ball_fires_when_the_ball_reaches_the_mouth() -> None:
    e = UbotSoccer2v2(rules=SHORT, vision="ssl")
    poses = [(-1.0, 0.0, 0.0), (-2.0, 0.5, 0.0), (1.0, 1.0, math.pi), (2.0, 0.5, math.pi)]
    e.reset(seed=0, options={"poses": poses, "ball": (-0.5, 0.0, -0.8, 0.0)})
    armed = e.encode_action("blue_0", -1.0, 0.0, 0.0, kick="on_ball", kick_force=9)
    for _ in range(12):
        e.step({"blue_0": armed})
    assert len(e.arena.world.kicks) == 1 and e.arena.world.ball_state()[2] > 1.0


# --- rewards ------------------------------------------------------------------------------
def test_reward_is_the_weighted_sum_of_the_terms_in_info() -> None:
    weights = RewardWeights(goal=3.0, ball_progress=2.0, robot_to_ball=0.5, possession=1.0,
                            energy=0.1)
    e = UbotSoccer2v2(rules=SHORT, reward_weights=weights)
    e.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(10):
        _, rewards, _, _, infos = e.step({a: rng.uniform(-1, 1, 6) for a in AGENTS})
        for agent in AGENTS:
            terms = infos[agent]["reward_terms"]
            assert set(terms) == set(REWARD_TERMS)
            total = sum(getattr(weights, k) * v for k, v in terms.items())
            assert rewards[agent] == pytest.approx(total)
            assert terms["energy"] <= 0.0


def test_the_robot_going_to_the_ball_earns_the_approach_term() -> None:
    e = UbotSoccer2v2(rules=SHORT)
    e.reset(seed=0, options={"ball": (0.0, 1.0)})
    target = e.encode_action("blue_0", 0.0, 0.8, math.pi / 2)
    approach = 0.0
    for _ in range(20):  # 2 s: the robot starts gently (0.65 m/s²)
        approach += e.step({"blue_0": target})[4]["blue_0"]["reward_terms"]["robot_to_ball"]
    assert approach > 0.5


# --- bad input ----------------------------------------------------------------------------
@pytest.mark.parametrize(("action", "message"), [
    (np.array([np.nan, 0, 0, 0, 0, 0]), "blue_1: action has non-finite values in target_x"),
    (np.array([0, 0, np.inf, 0, 0, 0]), "blue_1: action has non-finite values in target_theta"),
    (np.zeros(5), r"blue_1: action must have shape \(6,\)"),
    (np.zeros((2, 6)), r"blue_1: action must have shape \(6,\)"),
    ("left", "blue_1: action must be 6 numbers"),
])
def test_bad_actions_raise_naming_the_agent_and_change_nothing(action, message) -> None:
    e = UbotSoccer2v2(rules=SHORT)
    e.reset(seed=0)
    good = e.encode_action("blue_0", 1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match=message):
        e.step({"blue_0": good, "blue_1": action})
    assert e.arena.clients[0].target is None  # the good action was not applied either


def test_unknown_agents_and_non_dict_actions_raise() -> None:
    e = UbotSoccer2v2(rules=SHORT)
    with pytest.raises(RuntimeError, match="reset"):
        e.step({})
    e.reset(seed=0)
    with pytest.raises(ValueError, match="unknown agent 'red_0'"):
        e.step({"red_0": np.zeros(6)})
    with pytest.raises(TypeError, match="dict"):
        e.step([np.zeros(6)] * 4)
    with pytest.raises(ValueError, match="unknown agent"):
        e.observation_space("red_0")


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"decision_ticks": 0}, "decision_ticks"), ({"render_mode": "ascii"}, "render_mode"),
    ({"dribbler_level": 10}, "dribbler_level"), ({"vision": "moon"}, "vision profile"),
])
def test_bad_configuration_fails_at_construction(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        UbotSoccer2v2(**kwargs)


# --- pictures -----------------------------------------------------------------------------
def test_rgb_array_render_is_the_field_to_scale() -> None:
    e = UbotSoccer2v2(render_mode="rgb_array", rules=SHORT, pixels_per_metre=50.0)
    e.reset(seed=0)
    e.step({})
    frame = e.render()
    f = e.field
    assert frame.dtype == np.uint8 and frame.shape == (
        round(2 * (f.wall_half_width + f.wall_thickness) * 50),
        round(2 * (f.wall_half_length + f.wall_thickness) * 50), 3)
    assert e.metadata["render_fps"] == pytest.approx(10.0)


def test_human_render_opens_a_window(monkeypatch) -> None:
    pytest.importorskip("pygame", reason="the human render mode needs the render extra")
    monkeypatch.setitem(os.environ, "SDL_VIDEODRIVER", "dummy")
    e = UbotSoccer2v2(render_mode="human", rules=SHORT)
    e.reset(seed=0)
    e.step({})
    assert e.render() is None and e._viewer is not None
    e.close()


def test_docstring_documents_every_observation_entry() -> None:
    from teamserver.observation import OBSERVATION_FIELDS

    assert all(f"`{f.name}`" in UbotSoccer2v2.__doc__ for f in OBSERVATION_FIELDS)


# --- mirror symmetry ------------------------------------------------------------------------
def _turned(pose):
    x, y, theta = pose
    return (-x, -y, math.remainder(theta + math.pi, 2 * math.pi))


def test_swapping_teams_and_turning_the_field_gives_the_same_trajectories_in_team_frame(
        ) -> None:
    """Blue playing policy P from placement S sees exactly what yellow sees playing P from
    S turned by π with the colours swapped (noise-free vision and radio, so that the only
    randomness left, the robots' power-up phases, can be swapped too). The robots are built
    exactly to the design: each slot's own manufacturing scatter would not swap."""
    from ubot_env.bluetooth_link import LinkParams
    from ubot_env.manufacturing import ManufacturingTolerances
    from ubot_env.params import RobotParams

    exact = dataclasses.replace(RobotParams(), tolerances=ManufacturingTolerances.none())

    def episode(poses, ball, boots, plays):
        e = UbotSoccer2v2(rules=MatchRules(duration_s=3.0), vision="ideal",
                          link=LinkParams(jitter_ms=0), robots=[exact] * 4)
        obs, _ = e.reset(seed=0, options={"poses": poses, "ball": ball,
                                          "boot_offsets_ms": boots})
        seen = [obs]
        rng = np.random.default_rng(1)
        while e.agents:
            script = [rng.uniform(-0.6, 0.6, 6) for _ in range(4)]  # one per role
            obs, *_ = e.step({agent: script[role] for agent, role in plays.items()})
            seen.append(obs)
        return seen

    poses = [(-1.0, 0.4, 0.3), (-2.0, -0.6, 0.0), (1.2, -0.2, 2.5), (0.5, 1.0, -2.0)]
    ball = (-0.3, 0.25, 0.8, -0.4)
    boots = [0, 6, 12, 18]
    a = episode(poses, ball, boots, {"blue_0": 0, "blue_1": 1, "yellow_0": 2, "yellow_1": 3})
    swapped = [_turned(poses[2]), _turned(poses[3]), _turned(poses[0]), _turned(poses[1])]
    b = episode(swapped, (0.3, -0.25, -0.8, 0.4), [12, 18, 0, 6],
                {"yellow_0": 0, "yellow_1": 1, "blue_0": 2, "blue_1": 3})
    assert len(a) == len(b) == 31
    for step, (oa, ob) in enumerate(zip(a, b, strict=True)):
        for mine, theirs in (("blue_0", "yellow_0"), ("blue_1", "yellow_1"),
                             ("yellow_0", "blue_0"), ("yellow_1", "blue_1")):
            np.testing.assert_allclose(ob[theirs], oa[mine], atol=1e-5,
                                       err_msg=f"step {step}: {theirs} in B vs {mine} in A")


def test_the_reward_sums_refuse_rows_that_do_not_match():
    from ubot_env.reward_sums import RewardAccumulator
    from ubot_env.rewards import RewardWeights

    acc = RewardAccumulator(RewardWeights(), np.array([1.0, 1.0, -1.0, -1.0]))
    acc.tick([1.0, 0.0, 0.0, 0.0], np.zeros((4, 3)), 0.02)
    assert acc.terms[0][3] == pytest.approx(0.02)
    with pytest.raises(ValueError, match="4 robots"):
        acc.tick([1.0, 0.0], np.zeros((4, 3)), 0.02)
