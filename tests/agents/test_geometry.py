"""agents/geometry.py: segment_distance and line_clearance, written out for speed, give the
same bits as the helpers they stand for (sub, add, norm, min), edge values included."""

from __future__ import annotations

import math
import random
import struct

from agents import geometry as g


def _reference_distance(p, a, b) -> float:
    ab = g.sub(b, a)
    length2 = ab[0] ** 2 + ab[1] ** 2
    t = 0.0 if length2 < 1e-12 else ((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / length2
    return g.norm(g.sub(p, g.add(a, ab, min(1.0, max(0.0, t)))))


def _bits(x: float) -> bytes:
    return struct.pack("d", x)


def test_segment_distance_and_line_clearance_keep_the_helpers_bits() -> None:
    rng = random.Random(7)
    edges = [0.0, -0.0, 1.0, 1e-7, 1e-13, math.nan, math.inf, -math.inf, 2.5]

    def point():
        return tuple(rng.choice(edges) if rng.random() < 0.1 else rng.uniform(-5, 5)
                     for _ in range(2))

    for _ in range(20_000):
        p, a, b = point(), point(), point()
        if rng.random() < 0.05:
            b = a  # a degenerate segment
        assert _bits(g.segment_distance(p, a, b)) == _bits(_reference_distance(p, a, b))
        obstacles = [point() for _ in range(rng.randint(0, 4))]
        expected = min((_reference_distance(o, a, b) for o in obstacles), default=math.inf)
        assert _bits(g.line_clearance(a, b, obstacles)) == _bits(expected)


def test_segment_distance_is_the_distance_to_the_nearest_point_of_the_segment() -> None:
    assert g.segment_distance((0.0, 1.0), (-1.0, 0.0), (1.0, 0.0)) == 1.0
    assert g.segment_distance((3.0, 4.0), (-1.0, 0.0), (0.0, 0.0)) == 5.0  # past the end
    assert g.segment_distance((3.0, 4.0), (0.0, 0.0), (0.0, 0.0)) == 5.0  # a point
    assert g.line_clearance((0.0, 0.0), (1.0, 0.0), []) == math.inf
