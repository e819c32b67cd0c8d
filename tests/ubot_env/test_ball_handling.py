"""Kicker speeds per level and profile, recharge, dribbler grip, and the ball sensor."""

import math

import pytest

from controllers.param_checks import override
from ubot_env.params import RobotParams
from ubot_env.world import World


def _ball_at_mouth(world, robot=0, gap=0.002):
    world.set_ball(*world.ball_at_mouth(robot, gap))


@pytest.mark.parametrize(("profile", "paper", "within"), [("enhanced", 2.8, 0.02),
                                                          ("2015", 1.4, 0.1)])
def test_kick_speed_per_level_and_profile(profile, paper, within):
    """The ball leaves at the kicker model's speed for the level, along the heading; level 9
    is the paper's (calibrated for the enhanced driver, a result for the 2015 one)."""
    rp = override(RobotParams(), **{"kicker.profile": profile})
    speeds = []
    for level in (1, 5, 9):
        w = World(robots=[rp])
        w.set_robot_pose(0, 0.0, 0.0, 0.7)
        _ball_at_mouth(w)
        assert w.ball_sensor(0)
        assert w.fire_kicker(0, level)
        w.step(1)
        _, _, vx, vy = w.ball_state()
        speeds.append(math.hypot(vx, vy))
        model = rp.kicker.ball_speed(level, rp.battery, w.params.ball.mass)
        assert speeds[-1] == pytest.approx(model, rel=0.01)
        assert math.atan2(vy, vx) == pytest.approx(0.7, abs=1e-6)  # along the heading
    assert speeds[0] < speeds[1] < speeds[2] == pytest.approx(paper, rel=within)


def test_kicker_recharges_and_misses_an_absent_ball(world1):
    assert world1.fire_kicker(0, 9)  # no ball: the solenoid fires at nothing
    assert world1.ball_state()[2:] == (0.0, 0.0)
    _ball_at_mouth(world1)
    assert not world1.fire_kicker(0, 9)  # still recharging
    world1.step(int(world1.robot_params[0].kicker.recharge_time * 500) + 1)
    assert world1.fire_kicker(0, 9)
    world1.step(1)
    assert world1.ball_state()[2] == pytest.approx(2.8, rel=0.02)
    assert not world1.fire_kicker(0, 0)  # level 0 is no kick


def test_kick_adds_to_the_robot_motion(world1):
    world1.set_robot_pose(0, 0.0, 0.0, 0.0, vx=0.5)
    _ball_at_mouth(world1)
    world1.set_ball(*world1.ball_state()[:2], 0.5, 0.0)
    world1.fire_kicker(0, 9)
    world1.step(1)
    assert world1.ball_state()[2] == pytest.approx(0.5 + world1.robot_params[0].kicker.ball_speed(
        9, world1.robot_params[0].battery, world1.params.ball.mass), rel=0.01)


def _spin_with_ball(world, dribbler, ticks):
    world.set_dribbler(0, dribbler)
    world.set_duties(0, 0.12, 0.12, 0.12)  # ≈ 1.5 rad/s: a slow turn on the spot
    seen = []
    for _ in range(ticks):
        world.step()
        seen.append(world.ball_sensor(0))
    return seen


def test_dribbler_holds_the_ball_through_a_slow_turn(world1):
    _ball_at_mouth(world1)
    seen = _spin_with_ball(world1, 1.0, 150)  # 3 s: most of a turn
    assert abs(world1.robot_velocity(0)[2]) > 1.2
    assert all(seen)


def test_without_dribbler_the_ball_is_lost_in_the_turn(world1):
    _ball_at_mouth(world1)
    seen = _spin_with_ball(world1, 0.0, 75)
    assert not any(seen[-25:])


def test_dribbler_releases_when_switched_off(world1):
    _ball_at_mouth(world1)
    _spin_with_ball(world1, 1.0, 50)
    seen = _spin_with_ball(world1, 0.0, 75)
    assert seen[0] and not seen[-1]


def test_ball_sensor_only_sees_the_mouth(world1):
    _ball_at_mouth(world1, gap=0.005)
    assert world1.ball_sensor(0)
    _ball_at_mouth(world1, gap=0.03)  # too far in front
    assert not world1.ball_sensor(0)
    world1.set_ball(-0.2, 0.0)  # behind the robot
    assert not world1.ball_sensor(0)
    world1.set_ball(0.1, 0.06)  # beside the mouth
    assert not world1.ball_sensor(0)
