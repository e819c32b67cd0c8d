"""The referee: kick-offs, goals, balls out, stuck balls and the clock, from the truth it is fed."""

import math

import numpy as np
import pytest

from controllers.param_checks import ParameterError
from ubot_env.params import BallParams, FieldParams, RobotParams
from ubot_env.referee import MatchRules, Referee, from_team_frame, to_team_frame

FIELD = FieldParams()
R_BALL = BallParams().radius
R_ROBOT = RobotParams().radius
FAR = np.array([[-2.5, -1.5, 0.0], [-2.5, 1.5, 0.0], [2.5, -1.5, 0.0], [2.5, 1.5, 0.0]])


def referee(**rules) -> Referee:
    ref = Referee(MatchRules(**rules), FIELD, R_BALL, R_ROBOT, tick_ms=20)
    ref.start(np.random.default_rng(0))
    return ref


def test_team_frames_are_a_turn_by_pi_and_their_own_inverse() -> None:
    assert to_team_frame("blue", 1.0, 2.0, 0.5) == (1.0, 2.0, 0.5)
    x, y, theta = to_team_frame("yellow", 1.0, 2.0, 0.5)
    assert (x, y) == (-1.0, -2.0)
    assert theta == pytest.approx(0.5 - math.pi)
    assert from_team_frame("yellow", x, y, theta) == pytest.approx((1.0, 2.0, 0.5))


@pytest.mark.parametrize(("x", "team"), [(FIELD.half_length + R_BALL + 0.001, "blue"),
                                         (-FIELD.half_length - R_BALL - 0.001, "yellow")])
def test_whole_ball_past_the_line_between_the_posts_is_a_goal_then_the_other_side_kicks_off(
        x: float, team: str) -> None:
    ref = referee(first_kickoff="blue")
    event = ref.check(1000, (x, 0.2), FAR)
    assert event.kind == "goal" and event.team == team
    assert ref.score.of(team) == 1 and not ref.ended
    assert ref.kickoff_team == ("yellow" if team == "blue" else "blue")
    assert ref.events[-1].kind == "kickoff"


def test_a_ball_on_the_line_is_not_yet_a_goal() -> None:
    ref = referee()
    assert ref.check(1000, (FIELD.half_length + R_BALL - 0.001, 0.0), FAR) is None


def test_goal_ends_the_match_when_asked_or_at_the_goal_limit() -> None:
    ref = referee(goal_ends_episode=True)
    ref.check(20, (FIELD.half_length + 0.1, 0.0), FAR)
    assert ref.ended
    ref = referee(goal_limit=2)
    for k in range(2):
        ref.check(20 * k, (-FIELD.half_length - 0.1, 0.0), FAR)
        assert ref.ended == (k == 1)
    assert ref.score.yellow == 2


def test_kickoff_formation_puts_the_kicker_behind_the_ball_and_the_others_outside_the_circle(
        ) -> None:
    for first in ("blue", "yellow"):
        ref = referee(first_kickoff=first, formation_jitter=0.0)
        poses = ref.formation(np.random.default_rng(0))
        kicker = poses[0] if first == "blue" else poses[2]
        assert math.hypot(kicker[0], kicker[1]) == pytest.approx(0.25)
        others = [p for p in poses if p is not kicker]
        assert all(math.hypot(p[0], p[1]) >= FIELD.centre_circle_radius + R_ROBOT for p in others)
        # each team in its own half, facing the opponent goal
        assert poses[0][0] < 0 and poses[1][0] < 0 and poses[2][0] > 0 and poses[3][0] > 0
        assert math.cos(poses[0][2]) == pytest.approx(1.0)
        assert math.cos(poses[2][2]) == pytest.approx(-1.0)


def test_random_first_kickoff_comes_from_the_generator() -> None:
    ref = Referee(MatchRules(), FIELD, R_BALL, R_ROBOT, 20)
    teams = {ref.start(np.random.default_rng(seed)).team for seed in range(20)}
    assert teams == {"blue", "yellow"}


def test_ball_out_over_the_touch_line_comes_back_inside_where_it_left() -> None:
    ref = referee()
    event = ref.check(500, (1.0, FIELD.half_width + R_BALL + 0.01), FAR)
    assert event.kind == "ball_out"
    assert event.ball_to == pytest.approx((1.0, FIELD.half_width - 0.15))


def test_ball_out_beside_the_goal_is_not_a_goal() -> None:
    ref = referee()
    event = ref.check(500, (FIELD.half_length + 0.2, FIELD.goal_width / 2 + 0.1), FAR)
    assert event.kind == "ball_out" and ref.score.blue == 0
    assert abs(event.ball_to[0]) <= FIELD.half_length - 0.15 + 1e-9


def test_a_placed_ball_keeps_clear_of_robots() -> None:
    ref = referee()
    spot = (1.0, FIELD.half_width - 0.15)
    robots = np.array([[1.0, FIELD.half_width - 0.2, 0.0], *FAR[1:]])
    event = ref.check(500, (1.0, FIELD.half_width + 0.1), robots)
    gap = math.hypot(event.ball_to[0] - robots[0, 0], event.ball_to[1] - robots[0, 1])
    assert gap >= R_ROBOT + R_BALL + ref.rules.restart_clearance - 1e-9
    assert math.hypot(event.ball_to[0] - spot[0], event.ball_to[1] - spot[1]) < 0.5


def test_a_stuck_ball_is_dropped_on_the_halfway_line_after_the_stuck_time() -> None:
    ref = referee(stuck_time_s=2.0)
    for t in range(0, 2000, 20):
        assert ref.check(t, (1.5 + 0.0001 * (t % 40), -0.5), FAR) is None
    event = ref.check(2000, (1.5, -0.5), FAR)
    assert event.kind == "stuck" and event.ball_to == pytest.approx((0.0, -0.5))


def test_a_moving_ball_is_never_stuck() -> None:
    ref = referee(stuck_time_s=1.0)
    for t in range(0, 5000, 20):
        assert ref.check(t, (-1.0 + 0.0003 * t, 0.3), FAR) is None


def test_the_clock_counts_whole_ticks() -> None:
    ref = referee(duration_s=1.0)
    assert ref.duration_ticks == 50 and not ref.time_up(49) and ref.time_up(50)
    with pytest.raises(ParameterError, match="duration_s"):
        Referee(MatchRules(duration_s=1.003), FIELD, R_BALL, R_ROBOT, 20)


@pytest.mark.parametrize(("change", "field"), [
    ({"duration_s": 0.0}, "duration_s"), ({"first_kickoff": "red"}, "first_kickoff"),
    ({"goal_limit": 0}, "goal_limit"), ({"stuck_time_s": -1.0}, "stuck_time_s"),
    ({"kicking_formation": ((0.5, 0.0, 0.0), (-1.0, 0.0, 0.0))}, "kicking_formation"),
    ({"formation_jitter": float("nan")}, "formation_jitter"),
])
def test_bad_rules_fail_at_construction_naming_the_field(change: dict, field: str) -> None:
    with pytest.raises(ParameterError, match=field):
        MatchRules(**change)
