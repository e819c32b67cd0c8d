"""The scripted baseline team: its geometry, its actions, and the issue's bar (slow).

The bar: it beats a team that stands still in at least 90 % of 100 seeded
60 s matches, and draws or beats itself roughly evenly (the wins of each
colour balanced). Slow matches run on two worker processes.
"""

from __future__ import annotations

import math
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from agents import baseline as bl
from agents import geometry as geo
from agents.baseline import BaselineTeam
from agents.team import StillTeam, TeamSpec, play_match
from teamserver.observation import AGE_CAP, OBS_INDEX, ObservedRobot, decode_observation
from ubot_env.referee import MatchRules, from_team_frame
from ubot_env.soccer import UbotSoccer2v2

HALF_LENGTH = 3.025  # m; the default field's
OWN_GOAL = (-HALF_LENGTH, 0.0)
coordinate = st.floats(-2.0, 2.0, allow_nan=False)


def ball_seen(x=0.0, y=0.0, vx=0.0, vy=0.0, age=0.0) -> ObservedRobot:
    return ObservedRobot(x, y, 0.0, vx, vy, age)


# --- geometry ---------------------------------------------------------------------------------
def test_a_still_ball_stays_where_it_was_seen():
    assert bl.extrapolate_ball(ball_seen(1.0, -0.5, age=0.7)) == (1.0, -0.5)


def test_a_rolling_ball_is_rolled_on_by_its_age_and_slows_down():
    x, y = bl.extrapolate_ball(ball_seen(0.0, 0.0, 1.0, 0.0, age=0.5))
    assert x == pytest.approx(1.0 * 0.5 - 0.5 * bl.BALL_DECELERATION * 0.25)
    assert y == 0.0
    assert bl.rolled_velocity(ball_seen(0.0, 0.0, 1.0, 0.0, age=0.5)) == pytest.approx(
        (1.0 - bl.BALL_DECELERATION * 0.5, 0.0))


def test_an_old_sighting_of_a_rolling_ball_stops_where_the_ball_stops():
    old = ball_seen(0.0, 0.0, 0.0, -1.5, age=4.0)  # it stops after 1.5 / 0.4 = 3.75 s
    assert bl.extrapolate_ball(old) == pytest.approx((0.0, -1.5**2 / (2 * bl.BALL_DECELERATION)))
    assert bl.rolled_velocity(old) == (0.0, 0.0)


def test_a_held_ball_is_in_the_mouth():
    robot = ObservedRobot(1.0, 1.0, math.pi / 2, possession=True)
    assert bl.mouth_point(robot) == pytest.approx((1.0, 1.0 + bl.MOUTH_REACH))


def test_segment_distance():
    assert geo.segment_distance((0.5, 0.3), (0.0, 0.0), (1.0, 0.0)) == pytest.approx(0.3)
    assert geo.segment_distance((2.0, 0.0), (0.0, 0.0), (1.0, 0.0)) == pytest.approx(1.0)
    assert geo.line_clearance((0.0, 0.0), (1.0, 0.0), []) == math.inf


def test_the_aim_avoids_a_robot_in_front_of_one_half_of_the_goal():
    half_open = 0.28
    (gx, gy), clearance = bl.choose_aim((1.0, 0.0), HALF_LENGTH, half_open, [(2.6, 0.15)])
    assert gx == HALF_LENGTH and gy < 0.0 and clearance > bl.SHOT_CLEARANCE


def test_among_open_aims_the_previous_one_is_kept():
    (_, gy), clearance = bl.choose_aim((0.0, 0.0), HALF_LENGTH, 0.28, [], prefer_y=0.2)
    assert clearance == math.inf
    assert gy == pytest.approx(0.21)  # the candidate nearest 0.2


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_dribble_goes_round_a_robot_in_the_way_on_the_side_asked(side):
    ball, blocker = (0.0, 0.0), (0.4, 0.0)
    heading = bl.dribble_heading(ball, (HALF_LENGTH, 0.0), [blocker], side)
    assert 0.0 < side * heading <= math.radians(80.0)
    assert bl.dribble_clear(ball, heading, [blocker]) > bl.SHOT_CLEARANCE
    assert bl.dribble_heading(ball, (HALF_LENGTH, 0.0), [], side) == 0.0


def test_lined_up_behind_the_ball_the_robot_drives_through_it():
    target = bl.approach_target((-0.3, 0.0), 0.0, (0.0, 0.0), (1.0, 0.0))
    assert target == pytest.approx((-(bl.MOUTH_REACH - bl.PRESS), 0.0))


def test_off_the_line_the_robot_waits_further_back_on_it():
    target = bl.approach_target((-0.3, 0.08), 0.0, (0.0, 0.0), (1.0, 0.0))
    assert target[1] == 0.0 and target[0] < -(bl.MOUTH_REACH - bl.PRESS) - 0.1


@given(coordinate, coordinate, st.floats(-math.pi, math.pi))
def test_from_behind_the_target_is_on_the_line_behind_the_ball(x, y, heading):
    ball, direction = (0.0, 0.0), geo.from_angle(0.5)
    along, _ = geo.ball_frame((x, y), ball, direction)
    target = bl.approach_target((x, y), heading, ball, direction)
    t_along, t_left = geo.ball_frame(target, ball, direction)
    if along <= -0.5 * bl.MOUTH_REACH:
        assert t_left == pytest.approx(0.0, abs=1e-9)
        assert -(bl.MOUTH_REACH - bl.PRESS + bl.APPROACH_STANDOFF) - 1e-9 <= t_along
        assert t_along <= -(bl.MOUTH_REACH - bl.PRESS) + 1e-9


@given(coordinate, coordinate)
def test_from_the_wrong_side_the_robot_goes_round_the_ball_on_its_own_side(x, y):
    ball, direction = (0.0, 0.0), (1.0, 0.0)  # pushing toward +x; the robot is at +x
    along, left = geo.ball_frame((x, y), ball, direction)
    if along > -0.5 * bl.MOUTH_REACH:
        target = bl.approach_target((x, y), 0.0, ball, direction)
        t_along, t_left = geo.ball_frame(target, ball, direction)
        assert abs(t_left) == pytest.approx(bl.ROUND_CLEARANCE)
        assert t_left * left >= 0.0  # its own side: it does not cut across the ball
        assert t_along <= 0.0  # never past the ball: it does not push it back


def test_a_kick_is_on_target_only_into_the_open_goal_mouth():
    assert bl.kick_on_target((2.0, 0.0), 0.0, HALF_LENGTH, 0.28, [])
    assert not bl.kick_on_target((2.0, 0.0), 0.5, HALF_LENGTH, 0.28, [])  # wide
    assert not bl.kick_on_target((2.0, 0.0), math.pi, HALF_LENGTH, 0.28, [])  # backwards
    assert not bl.kick_on_target((2.0, 0.0), 0.0, HALF_LENGTH, 0.28, [(2.6, 0.05)])  # blocked


def test_the_defender_stands_on_the_line_from_its_goal_to_the_ball():
    post = bl.defender_post((0.0, 1.0), OWN_GOAL)
    assert geo.norm(geo.sub(post, OWN_GOAL)) == pytest.approx(bl.DEFENDER_DISTANCE)
    assert geo.segment_distance(post, OWN_GOAL, (0.0, 1.0)) == pytest.approx(0.0, abs=1e-12)


def test_the_defender_stays_in_front_of_its_goal_when_the_ball_is_level_with_it():
    post = bl.defender_post((-HALF_LENGTH - 0.1, 1.0), OWN_GOAL)
    assert post[0] > -HALF_LENGTH + 0.1


def test_a_shot_at_the_goal_is_intercepted_on_its_path():
    post = bl.defender_post((0.0, 0.0), OWN_GOAL)
    spot = bl.intercept_point((0.0, 0.5), (-2.0, -0.2), post, -HALF_LENGTH, 0.5)
    assert spot is not None
    assert geo.segment_distance(spot, (0.0, 0.5), (-HALF_LENGTH, 0.5 - 0.2 * 1.5125)) < 1e-9
    assert bl.intercept_point((0.0, 0.5), (2.0, 0.0), post, -HALF_LENGTH, 0.5) is None  # away
    assert bl.intercept_point((0.0, 0.5), (-2.0, 1.0), post, -HALF_LENGTH, 0.5) is None  # wide
    assert bl.intercept_point((0.0, 0.5), (-0.1, 0.0), post, -HALF_LENGTH, 0.5) is None  # slow


def test_the_roles_swap_only_past_the_hysteresis():
    assert bl.pick_attacker((1.0, 1.0), None) == 0  # a tie: _0 attacks
    assert bl.pick_attacker((1.2, 1.0), None) == 1
    assert bl.pick_attacker((1.2, 1.0), 0) == 0  # nearer, but not by enough
    assert bl.pick_attacker((1.2, 1.2 - bl.ROLE_HYSTERESIS - 0.01), 0) == 1
    assert bl.pick_attacker((math.inf, 3.0), 0) == 1  # a robot whose pose is unknown


def test_a_robot_in_the_way_is_passed_beside():
    start, target, obstacle = (0.0, 0.0), (2.0, 0.0), (1.0, 0.05)
    way = bl.detour(start, target, [obstacle])
    assert geo.norm(geo.sub(way, obstacle)) == pytest.approx(bl.PATH_CLEARANCE)
    assert way[1] < 0.0  # on the side away from it
    assert bl.detour(start, target, [(1.0, 1.0)]) == target


def test_a_robot_beside_or_behind_is_not_in_the_way():
    """Two robots side by side that each stepped round the other would drift together."""
    start, target = (0.0, 0.0), (0.0, 2.0)
    assert bl.detour(start, target, [(0.25, -0.02), (0.0, -0.3)]) == target


# --- the team in the env ------------------------------------------------------------------
def make_env(duration_s: float = 60.0, **kwargs) -> UbotSoccer2v2:
    return UbotSoccer2v2(rules=MatchRules(duration_s=duration_s), **kwargs)


@pytest.mark.parametrize("relative", [False, True])
def test_actions_are_valid_and_only_for_its_own_agents(relative):
    env = make_env(relative_targets=relative)
    observations, _ = env.reset(seed=3)
    teams = {team: BaselineTeam() for team in ("blue", "yellow")}
    for k, (team, policy) in enumerate(teams.items()):
        policy.reset(TeamSpec.of(env, team), seed=k)
    for _ in range(40):
        actions = {}
        for team, policy in teams.items():
            mine = {a: o for a, o in observations.items() if a.startswith(team)}
            chosen = policy.act(mine)
            assert set(chosen) <= set(mine)
            for agent, action in chosen.items():
                assert action.shape == (6,) and np.all(np.isfinite(action))
                assert env.action_space(agent).contains(action)
            actions.update(chosen)
        observations, *_ = env.step(actions)
    assert set(teams["blue"].intents.values()) <= {
        "shoot", "advance", "dribble", "escape", "guard", "block", "clear", "support"}


def test_the_same_observations_and_seed_give_the_same_actions():
    env = make_env()
    observations, _ = env.reset(seed=5)
    mine = {a: o for a, o in observations.items() if a.startswith("blue")}
    first, second = BaselineTeam(), BaselineTeam()
    for policy in (first, second):
        policy.reset(TeamSpec.of(env, "blue"), seed=7)
    copies = {a: o.copy() for a, o in mine.items()}
    a, b = first.act(mine), second.act(mine)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert all(np.array_equal(mine[k], copies[k]) for k in mine)  # observations left alone


def test_a_robot_whose_pose_is_not_known_yet_is_left_holding():
    """Just after a kick-off no status packet may have come yet (the observation reads
    zeros, age 5 s): that robot gets no action, so it holds."""
    env = make_env()
    observations, _ = env.reset(seed=1)
    blind = observations["blue_1"].copy()
    for name in ("self_status_age", "self_vision_age"):
        blind[OBS_INDEX[name]] = AGE_CAP
    buddy = observations["blue_0"].copy()
    for name in ("mate_status_age", "mate_vision_age"):
        buddy[OBS_INDEX[name]] = AGE_CAP
    assert decode_observation(blind).me.age == AGE_CAP
    team = BaselineTeam()
    team.reset(TeamSpec.of(env, "blue"), seed=0)
    actions = team.act({"blue_0": buddy, "blue_1": blind})
    assert set(actions) == {"blue_0"}
    assert team.attacker == 0


def test_one_agent_alone_still_gets_its_action():
    env = make_env()
    observations, _ = env.reset(seed=2)
    team = BaselineTeam()
    team.reset(TeamSpec.of(env, "yellow"), seed=0)
    assert set(team.act({"yellow_1": observations["yellow_1"]})) == {"yellow_1"}
    assert team.act({}) == {}


@pytest.mark.parametrize("colour", ["blue", "yellow"])
@pytest.mark.parametrize("vision", ["ssl", "lab"])
def test_in_ten_seconds_it_scores_against_a_still_team(colour, vision):
    env = make_env(10.0, vision=vision)
    blue, yellow = ((BaselineTeam(), StillTeam()) if colour == "blue"
                    else (StillTeam(), BaselineTeam()))
    result = play_match(env, blue, yellow, seed=4)
    assert result.goals_for(colour) >= 1
    assert result.goals_against(colour) == 0


@pytest.mark.parametrize("colour", ["blue", "yellow"])
@pytest.mark.parametrize("start", [(0.4, 0.0, math.pi), (0.3, 0.05, 0.0), (0.5, -0.2, 2.0)])
def test_from_the_wrong_side_it_goes_round_and_never_pushes_the_ball_home(colour, start):
    """The attacker starts between the ball and the opponent goal: it must go round
    the ball (never moving it toward its own goal) and then push it upfield."""
    other = "yellow" if colour == "blue" else "blue"
    team_poses = {colour: [start, (-2.5, 0.0, 0.0)], other: [(-2.9, 1.8, 0.0), (-2.9, -1.8, 0.0)]}
    poses = [from_team_frame(team, *pose) for team in ("blue", "yellow")
             for pose in team_poses[team]]
    env = make_env(20.0)
    observations, _ = env.reset(seed=0, options={"poses": poses, "ball": (0.0, 0.0)})
    team = BaselineTeam()
    team.reset(TeamSpec.of(env, colour), seed=0)
    sign = 1.0 if colour == "blue" else -1.0
    upfield = []
    for _ in range(50):
        actions = team.act({a: o for a, o in observations.items() if a.startswith(colour)})
        observations, *_ = env.step(actions)
        upfield.append(sign * float(env.truth().ball[0]))
    assert min(upfield) > -0.02
    assert upfield[-1] > 0.3


def test_a_seeded_match_is_repeatable():
    def states() -> list[np.ndarray]:
        seen: list[np.ndarray] = []
        play_match(make_env(5.0), BaselineTeam(), BaselineTeam(), seed=9,
                   on_step=lambda env, infos: seen.append(env.state()))
        return seen

    first, second = states(), states()
    assert len(first) == len(second) == 50
    assert all(np.array_equal(a, b) for a, b in zip(first, second, strict=True))


# --- the bar (slow) -------------------------------------------------------------------------
def _play(args: tuple[int, str, str, str]) -> tuple[int, int]:
    """One 60 s match; returns (goals of the baseline or blue, goals of the other side)."""
    seed, vision, opponent, colour = args
    env = make_env(vision=vision)
    other = StillTeam() if opponent == "still" else BaselineTeam()
    blue, yellow = (BaselineTeam(), other) if colour == "blue" else (other, BaselineTeam())
    score = play_match(env, blue, yellow, seed=seed).score
    return score if colour == "blue" else (score[1], score[0])


def _play_all(jobs: list[tuple[int, str, str, str]]) -> list[tuple[int, int]]:
    # fork: the workers inherit this test module (it is not importable by name).
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("fork")) as pool:
        return list(pool.map(_play, jobs))


def binomial_two_sided(k: int, n: int) -> float:
    """Two-sided p-value of k successes in n fair trials (sum of outcomes as unlikely)."""
    probabilities = [math.comb(n, i) / 2**n for i in range(n + 1)]
    return min(1.0, sum(p for p in probabilities if p <= probabilities[k] * (1 + 1e-9)))


def test_binomial_two_sided():
    assert binomial_two_sided(5, 10) == pytest.approx(1.0)
    assert binomial_two_sided(0, 10) == pytest.approx(2 / 1024)
    assert binomial_two_sided(10, 10) == pytest.approx(2 / 1024)


@pytest.mark.slow
def test_it_beats_a_still_team_in_nine_matches_of_ten():
    """100 seeded 60 s matches, ssl vision, half of them as yellow."""
    jobs = [(seed, "ssl", "still", ("blue", "yellow")[seed % 2]) for seed in range(100)]
    scores = _play_all(jobs)
    wins = sum(f > a for f, a in scores)
    goals = sum(f for f, _ in scores) / len(scores)
    against = sum(a for _, a in scores) / len(scores)
    print(f"\nbaseline vs still (ssl): {wins}/100 wins, {goals:.2f} goals for and "
          f"{against:.2f} against per match")
    assert wins >= 90, f"won {wins} of 100; scores {scores}"


@pytest.mark.slow
def test_it_mostly_beats_a_still_team_with_the_papers_late_vision():
    """No bar in the issue; a regression guard with the lab's 0.5–1 s latency."""
    jobs = [(seed, "lab", "still", ("blue", "yellow")[seed % 2]) for seed in range(20)]
    scores = _play_all(jobs)
    wins = sum(f > a for f, a in scores)
    print(f"\nbaseline vs still (lab): {wins}/20 wins, "
          f"{sum(f for f, _ in scores) / 20:.2f} goals per match")
    assert wins >= 16, f"won {wins} of 20; scores {scores}"


@pytest.mark.slow
def test_against_itself_neither_colour_wins_more():
    """40 seeded 60 s matches of the baseline against itself: the decisive ones split
    evenly between the colours (two-sided binomial test, not significant at 1 %)."""
    scores = _play_all([(seed, "ssl", "self", "blue") for seed in range(40)])
    blue = sum(b > y for b, y in scores)
    yellow = sum(y > b for b, y in scores)
    p = binomial_two_sided(blue, blue + yellow)
    print(f"\nbaseline vs baseline: blue {blue}, yellow {yellow}, draws {40 - blue - yellow}; "
          f"{sum(b + y for b, y in scores) / 40:.2f} goals per match; p = {p:.2f}")
    assert blue + yellow >= 10, f"too few decisive matches to judge: {scores}"
    assert p > 0.01, f"blue {blue} vs yellow {yellow}: {scores}"
