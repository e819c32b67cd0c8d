"""The field's static geometry in a pymunk space: walls, goals and the lines' queries."""

from __future__ import annotations

import pymunk

from ubot_env.params import FieldParams

WALL_COLLISION = 1
GOAL_COLLISION = 2


def add_field(space: pymunk.Space, params: FieldParams) -> list[pymunk.Shape]:
    """Add the four walls and both goals to ``space``'s static body; return the shapes.

    Walls are thick segments whose inner faces sit at ``wall_half_length`` /
    ``wall_half_width``; each goal is two side walls and a back wall behind its
    goal line, with the posts at ``±goal_width/2`` (inner faces).
    """
    body = space.static_body
    shapes: list[pymunk.Shape] = []
    hx, hy = params.wall_half_length, params.wall_half_width
    r = params.wall_thickness / 2
    # Extend the walls past the corners so the corner has no gap.
    for a, b in (
        ((-hx - 2 * r, -hy - r), (hx + 2 * r, -hy - r)),
        ((-hx - 2 * r, hy + r), (hx + 2 * r, hy + r)),
        ((-hx - r, -hy - 2 * r), (-hx - r, hy + 2 * r)),
        ((hx + r, -hy - 2 * r), (hx + r, hy + 2 * r)),
    ):
        wall = pymunk.Segment(body, a, b, r)
        wall.collision_type = WALL_COLLISION
        shapes.append(wall)
    g = params.goal_wall_thickness / 2
    gy = params.goal_width / 2 + g
    for side in (-1.0, 1.0):
        x0 = side * params.half_length
        x1 = side * (params.half_length + params.goal_depth + g)
        for a, b in (((x0, -gy), (x1, -gy)), ((x0, gy), (x1, gy)), ((x1, -gy), (x1, gy))):
            wall = pymunk.Segment(body, a, b, g)
            wall.collision_type = GOAL_COLLISION
            shapes.append(wall)
    for shape in shapes:
        shape.elasticity = (params.goal_elasticity if shape.collision_type == GOAL_COLLISION
                            else params.wall_elasticity)
        shape.friction = params.wall_friction
    space.add(*shapes)
    return shapes


def goal_scored(params: FieldParams, x: float, y: float, ball_radius: float) -> int:
    """+1 if the whole ball is past the +x goal line between the posts, −1 for −x, else 0."""
    if abs(y) > params.goal_width / 2:
        return 0
    if x > params.half_length + ball_radius:
        return 1
    if x < -params.half_length - ball_radius:
        return -1
    return 0


def in_playing_area(params: FieldParams, x: float, y: float, margin: float = 0.0) -> bool:
    """Whether (x, y) lies inside the field lines, grown by ``margin`` (m)."""
    return abs(x) <= params.half_length + margin and abs(y) <= params.half_width + margin
