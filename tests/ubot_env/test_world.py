"""World bookkeeping: bit-identical replays, encoders, bad inputs, timing."""

import math

import numpy as np
import pytest

from ubot_env.config import ParameterError
from ubot_env.world import World


def _scripted_match(seed_offset=0.0):
    w = World(robots=4)
    for i, (x, y) in enumerate([(-1.0, 0.3), (-1.0, -0.3), (1.0, 0.3), (1.0, -0.3)]):
        w.set_robot_pose(i, x, y, 0.0 if x < 0 else math.pi)
    w.set_ball(0.0, 0.02)
    for t in range(300):
        for i in range(4):
            a = 0.05 * t + i + seed_offset
            w.set_duties(i, 0.8 * math.sin(a), 0.8 * math.cos(1.3 * a), 0.5 * math.sin(0.7 * a))
            w.set_dribbler(i, 1.0 if i % 2 else 0.0)
        if t % 40 == 0:
            w.fire_kicker(t // 40 % 4, 9)
        w.step()
    return w.state()


def test_same_inputs_give_bit_identical_states():
    a, b = _scripted_match(), _scripted_match()
    for name in ("robot_poses", "robot_velocities", "ball", "wheel_speeds", "encoders"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    c = _scripted_match(seed_offset=1e-3)
    assert not np.array_equal(a.robot_poses, c.robot_poses)


def test_robots_stay_inside_the_walls_when_driven_hard():
    s = _scripted_match()
    w = World(robots=0)
    f = w.params.field
    assert (np.abs(s.robot_poses[:, 0]) < f.wall_half_length).all()
    assert (np.abs(s.robot_poses[:, 1]) < f.wall_half_width).all()
    assert np.isfinite(s.robot_velocities).all()


def test_encoders_count_1200_per_wheel_turn(world1):
    world1.set_duties(0, 0.1, 0.1, 0.1)  # slow spin: all wheels roll the same way, no slip
    world1.step(200)
    before = world1.encoder_counts(0)
    turned = world1.robot_pose(0)[2]
    world1.step(250)
    after = world1.encoder_counts(0)
    dtheta = math.remainder(world1.robot_pose(0)[2] - turned, 2 * math.pi) % (2 * math.pi)
    rp = world1.robot_params[0]
    # Spinning by dθ rolls each wheel by R·dθ, i.e. R·dθ / (2π r) turns.
    turns = rp.wheel_base * (dtheta + 2 * math.pi * 0) / (2 * math.pi * rp.wheel.radius)
    for k in range(3):
        assert after[k] - before[k] == pytest.approx(1200 * turns, rel=0.01)


def test_duties_are_clipped_to_full_scale(world1):
    world1.set_duties(0, 5.0, -5.0, 0.0)
    world1.step(100)
    fast = world1.robot_velocity(0)[0]
    w2 = World(robots=1)
    w2.set_robot_pose(0, 0.0, 0.0, 0.0)
    w2.set_ball(*world1.ball_state())
    w2.set_duties(0, 1.0, -1.0, 0.0)
    w2.step(100)
    assert fast == w2.robot_velocity(0)[0]


def test_teleports_reject_non_finite_values(world1):
    with pytest.raises(ValueError, match="theta"):
        world1.set_robot_pose(0, 0.0, 0.0, math.nan)
    with pytest.raises(ValueError, match="vx"):
        world1.set_ball(0.0, 0.0, math.inf, 0.0)
    with pytest.raises(ParameterError, match="robots"):
        World(robots=-1)
    with pytest.raises(ValueError, match="robot 0: motor duties must be finite"):
        world1.set_duties(0, 0.1, math.nan, 0.0)
    with pytest.raises(ValueError, match="robot 0: dribbler duty must be finite"):
        world1.set_dribbler(0, math.inf)


def test_time_is_an_integer_count_of_substeps(world1):
    world1.step()
    world1.step(3)
    assert world1.time_ms == 26 and world1.substeps == 13
