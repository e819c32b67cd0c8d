"""World bookkeeping: bit-identical replays, encoders, bad inputs, timing."""

import math

import numpy as np
import pytest

from controllers.param_checks import ParameterError, override
from ubot_env import drivetrain
from ubot_env.params import RobotParams
from ubot_env.world import BALL_COLLISION, ROBOT_COLLISION, World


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


def test_encoders_count_1200_per_wheel_turn():
    # One contact row (no row offset) so the lever arm is exactly R.
    world1 = World(robots=[override(RobotParams(), **{"wheel.row_offset": 0.0})])
    world1.set_robot_pose(0, 0.0, 0.0, 0.0)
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


def _pushing_the_ball(world, ticks):
    """Robot 0 drives into the ball, holds it on its dribbler a while and then kicks it;
    the others turn; later the ball is thrown at a wall."""
    for t in range(ticks):
        world.set_duties(0, 0.6, -0.6, 0.05 * math.sin(0.1 * t))
        world.set_dribbler(0, 1.0)
        for i in range(1, world.n_robots):
            world.set_duties(i, 0.5 * math.sin(0.07 * t + i), 0.5, -0.4)
        if world.ball_sensor(0) and t > 70:
            world.fire_kicker(0, 5)
        if t == 120:
            world.set_ball(1.0, 1.0, 7.0, 3.0)  # fast: its substeps are cut in pieces
        yield t


def _kick_off(world):
    world.set_robot_pose(0, -0.3, 0.0, 0.0)
    for i in range(1, world.n_robots):
        world.set_robot_pose(i, 0.8, 0.5 * i - 0.75, 1.0)
    world.set_ball(0.0, 0.0)


def test_compiled_substeps_give_the_bits_of_pymunks_own_step():
    """World.step runs its substeps in compiled code, calling chipmunk directly; with a
    collision handler registered it keeps to pymunk's Python Space.step. Same bits."""
    native, python = World(robots=3), World(robots=3)
    contacts = []
    python.space.on_collision(ROBOT_COLLISION, BALL_COLLISION,
                              post_solve=lambda arbiter, space, data: contacts.append(1))
    for w in (native, python):
        _kick_off(w)
        w.step(1)  # pymunk's own first step: it checks the new bodies' masses
    for _ in zip(_pushing_the_ball(native, 200), _pushing_the_ball(python, 200), strict=True):
        assert native._native.quiet() and not python._native.quiet()
        native.step(3)
        python.step(3)
        native.step(1)
        python.step(1)
        assert np.array_equal(native._bodies, python._bodies)
        assert np.array_equal(native._encoders, python._encoders)
        assert np.array_equal(native._wheel_s, python._wheel_s)
    assert contacts and native.kicks and native.kicks == python.kicks


def test_a_post_step_callback_still_runs_after_the_step():
    world = World(robots=1)
    world.step(1)
    seen = []
    world.space.add_post_step_callback(lambda space, key: seen.append(world.time_ms), "probe")
    world.step(2)
    assert seen == [2]  # once, after that step's first substep (World.time_ms moves after)
    world.step(2)
    assert seen == [2] and world._native.quiet()


def test_the_read_out_is_the_rule_on_the_bodies_after_every_step_and_teleport():
    """World.robot_poses and World.ball_sensor come from drivetrain.read_out, made with every
    new state of the bodies: they equal the rule worked on the bodies as they are now
    (θ wrapped by Python's float %, the break-beam's reach in the mouth), to the bit."""
    world = World(robots=2)
    rng = np.random.default_rng(5)
    radius = world.params.ball.radius

    def check():
        for i in range(2):
            x, y, theta = world._pose_raw(i)
            expected = (x, y, (theta + math.pi) % (2 * math.pi) - math.pi)
            assert tuple(world.robot_poses()[i].tolist()) == expected
            rp = world.robot_params[i]
            gap, lateral = world._mouth(i)
            seen = abs(lateral) <= rp.mouth_width / 2 and -radius <= gap <= rp.ball_sensor_range
            assert world.ball_sensor(i) is seen
        # All sensors in one call, and the ball's position alone: the same readings.
        assert world.ball_sensors() == [float(world.ball_sensor(i)) for i in range(2)]
        assert world.ball_xy() == world.ball_state()[:2]

    seen_any = False
    for k in range(200):
        if k % 3 == 0:  # a teleport: set_robot_pose and set_ball read the bodies back
            x, y, theta = rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-20, 20)
            world.set_robot_pose(0, x, y, theta)
            world.set_ball(*world.ball_at_mouth(0, gap=rng.uniform(-0.01, 0.03)))
        else:
            if k % 10 == 1:  # pymunk's own Space.step: World.step's Python path
                world.space.add_post_step_callback(lambda space, key: None, k)
                assert not world._native.quiet()
            world.set_duties(0, *rng.uniform(-1, 1, 3))
            world.set_dribbler(0, 1.0)
            world.step(int(rng.integers(1, 4)))
        check()
        seen_any = seen_any or world.ball_sensor(0)
    assert seen_any  # the sensor's both answers were checked
    poses = world.robot_poses()
    poses[:] = 99.0  # a copy: the caller's to change
    assert world.robot_poses()[0, 0] != 99.0


def test_the_sensors_use_the_kernels_mouth_arithmetic():
    """World.ball_sensor works in plain floats; drivetrain.mouth_coordinates (the kernel's)
    gives the very same bits."""
    world = World(robots=1)
    rng = np.random.default_rng(3)
    rp, radius = world.robot_params[0], world.params.ball.radius
    for _ in range(300):
        x, y, theta = rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-20, 20)
        world.set_robot_pose(0, x, y, theta)
        bx, by = x + rng.normal(0, 0.15), y + rng.normal(0, 0.15)
        world.set_ball(bx, by)
        expected = drivetrain.mouth_coordinates(*world._pose_raw(0), *world.ball_state()[:2],
                                                rp.front_offset, radius)
        assert world._mouth(0) == expected


def test_the_port_reads_and_writes_the_worlds_own_arrays_and_follows_a_replaced_one():
    world = World(robots=2)
    world.set_duties(1, 0.25, -0.5, 1.0)
    world.port.set_dribbler(0, 0.75)
    assert world.duties[1].tolist() == [0.25, -0.5, 1.0] and world.dribbler[0] == 0.75
    world._encoders[1] = (7, -8, 9)
    assert world.encoder_counts(1) == world.port.encoder_counts(1) == (7, -8, 9)
    replaced = np.zeros((2, 3))
    world.duties = replaced
    world.set_duties(0, 0.5, 0.5, 0.5)
    assert world.duties is replaced and replaced[0].tolist() == [0.5, 0.5, 0.5]
    with pytest.raises(ValueError, match="motor duties must be finite"):
        world.set_duties(0, math.nan, 0.0, 0.0)
    with pytest.raises(ValueError, match="C-contiguous"):
        world.duties = np.zeros((3, 2)).T
