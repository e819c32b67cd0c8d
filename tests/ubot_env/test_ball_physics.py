"""The ball: rolling deceleration, bounces, goals, and no tunnelling at 8 m/s."""

import math

import numpy as np
import pytest

from controllers.param_checks import override
from ubot_env.field import goal_scored, in_playing_area
from ubot_env.params import WorldParams
from ubot_env.world import World


@pytest.mark.parametrize("decel", [0.4, 0.3])
def test_rolling_deceleration_is_the_parameter(decel):
    w = World(override(WorldParams(), **{"ball.rolling_deceleration": decel}), robots=0)
    w.set_ball(-2.0, 0.0, 2.0, 0.0)
    w.step(250)  # 0.5 s
    v0 = w.ball_state()[2]
    w.step(500)  # 1 s more
    v1 = w.ball_state()[2]
    assert (v0 - v1) / 1.0 == pytest.approx(decel, rel=0.01)
    # It comes to rest and never rolls back.
    w.step(5000)
    x, y, vx, vy = w.ball_state()
    assert vx == 0.0 and vy == 0.0 and x > -2.0


def test_wall_bounce_restitution():
    w = World(robots=0)
    f = w.params.field
    w.set_ball(0.0, f.wall_half_width - 0.5, 0.0, 2.0)  # straight at the +y wall
    speeds = []
    for _ in range(300):
        w.step(1)
        speeds.append(w.ball_state()[3])
    v_in = max(speeds)
    v_out = -min(speeds)
    assert v_out / v_in == pytest.approx(0.64, abs=0.05)  # 0.8 × 0.8, pymunk multiplies


def _shots(n):
    return [(math.cos(a), math.sin(a)) for a in np.linspace(0, 2 * math.pi, n, endpoint=False)]


def _depth_into(segment, x, y, ball_radius):
    """How deep a ball at (x, y) sinks into a thick static segment, m (≤ 0: not touching)."""
    ax, ay = segment.a
    bx, by = segment.b
    t = ((x - ax) * (bx - ax) + (y - ay) * (by - ay)) / ((bx - ax) ** 2 + (by - ay) ** 2)
    t = min(1.0, max(0.0, t))
    d = math.hypot(x - ax - t * (bx - ax), y - ay - t * (by - ay))
    return segment.radius + ball_radius - d


def test_no_tunnelling_through_walls_or_goals_at_8_m_s():
    w = World(robots=0)
    f = w.params.field
    r = w.params.ball.radius
    starts = [(0.0, 0.0), (f.half_length - 0.3, 0.0), (-f.half_length + 0.3, 0.25),
              (f.half_length + 0.1, 0.0), (f.half_length + 0.3, f.goal_width / 2 + 0.1)]
    for sx, sy in starts:  # the last two: inside a goal, and beside one
        for dx, dy in _shots(48):
            w.set_ball(sx, sy, 8.0 * dx, 8.0 * dy)
            for _ in range(150):
                w.step(1)
                x, y, _, _ = w.ball_state()
                assert abs(x) < f.wall_half_length and abs(y) < f.wall_half_width, (sx, sy, dx, dy)
                deepest = max(_depth_into(s, x, y, r) for s in w.field_shapes)
                assert deepest < 0.01, (sx, sy, dx, dy)  # sinks less than 1 cm into any wall


def test_no_tunnelling_through_robots_at_8_m_s():
    w = World(robots=4)
    r = w.robot_params[0]
    ring = [(0.6, 0.0), (0.0, 0.6), (-0.6, 0.0), (0.0, -0.6)]
    for i, (x, y) in enumerate(ring):
        w.set_robot_pose(i, x, y, math.atan2(-y, -x))  # flat fronts face the ball
    for dx, dy in _shots(72):
        w.set_ball(0.0, 0.0, 8.0 * dx, 8.0 * dy)
        for _ in range(60):
            w.step(1)
            bx, by, _, _ = w.ball_state()
            for i in range(4):
                px, py, _ = w.robot_pose(i)
                # Never deeper than 1 cm into a robot's outline.
                assert math.hypot(bx - px, by - py) > r.front_offset + w.params.ball.radius - 0.01


def test_goal_detection_needs_the_whole_ball_past_the_line():
    f = WorldParams().field
    r = WorldParams().ball.radius
    assert goal_scored(f, f.half_length + r + 0.001, 0.0, r) == 1
    assert goal_scored(f, f.half_length + r - 0.001, 0.0, r) == 0
    assert goal_scored(f, -f.half_length - r - 0.001, 0.2, r) == -1
    assert goal_scored(f, f.half_length + 0.1, f.goal_width / 2 + 0.01, r) == 0
    assert in_playing_area(f, 0.0, 0.0) and not in_playing_area(f, 0.0, f.half_width + 0.01)


def test_a_shot_ends_in_the_goal_and_stays_there():
    w = World(robots=0)
    f = w.params.field
    w.set_ball(f.half_length - 1.0, 0.1, 4.0, 0.0)
    w.step(1000)
    x, y, _, _ = w.ball_state()
    assert goal_scored(f, x, y, w.params.ball.radius) == 1
