"""Plane geometry for scripted agents: points are ``(x, y)`` tuples in metres, angles in
radians (any frame; the baseline team uses its team frame)."""

from __future__ import annotations

import math
from typing import Final

# math functions without a mypyc primitive, bound once: compiled, math.<name>(...) looks
# the name up in the module at every call, a third of the call's cost.
_hypot: Final = math.hypot
_atan2: Final = math.atan2
_remainder: Final = math.remainder

Point = tuple[float, float]

def add(a: Point, b: Point, scale: float = 1.0) -> Point:
    return a[0] + scale * b[0], a[1] + scale * b[1]


def sub(a: Point, b: Point) -> Point:
    return a[0] - b[0], a[1] - b[1]


def norm(a: Point) -> float:
    return _hypot(a[0], a[1])


def unit(a: Point, fallback: Point = (1.0, 0.0)) -> Point:
    n = norm(a)
    return (a[0] / n, a[1] / n) if n > 1e-9 else fallback


def angle_of(a: Point) -> float:
    return _atan2(a[1], a[0])


def from_angle(theta: float) -> Point:
    return math.cos(theta), math.sin(theta)


def angle_diff(a: float, b: float) -> float:
    """a − b wrapped to [−π, π]."""
    return _remainder(a - b, 2 * math.pi)


def ball_frame(point: Point, ball: Point, direction: Point) -> tuple[float, float]:
    """``point`` relative to ``ball`` as (along ``direction``, to its left), m."""
    rel = sub(point, ball)
    return (rel[0] * direction[0] + rel[1] * direction[1],
            direction[0] * rel[1] - direction[1] * rel[0])


def segment_distance(p: Point, a: Point, b: Point) -> float:
    """Distance from point ``p`` to the segment ``a``–``b``."""
    # The arithmetic of sub, add and norm written out, in their order (the same bits):
    # the baseline measures every shot and dribble line against every robot, so this is
    # its most called function.
    ax, ay = a
    abx, aby = b[0] - ax, b[1] - ay
    length2 = abx ** 2 + aby ** 2
    t = 0.0 if length2 < 1e-12 else ((p[0] - ax) * abx + (p[1] - ay) * aby) / length2
    t = t if t > 0.0 else 0.0  # max(0.0, t), NaN and -0.0 included
    t = t if t < 1.0 else 1.0  # min(1.0, t)
    return _hypot(p[0] - (ax + t * abx), p[1] - (ay + t * aby))


def line_clearance(a: Point, b: Point, obstacles: list[Point]) -> float:
    """How near the nearest obstacle centre comes to the segment ``a``–``b`` (inf if none)."""
    best = math.inf
    first = True
    for o in obstacles:  # min(): the first of equal distances, a NaN first kept
        d = segment_distance(o, a, b)
        if first or d < best:
            best, first = d, False
    return best
