"""The reward terms summed over one env step (``ubot_env.rewards`` says what each term is).

mypyc compiles this module (``ubot_compiled.build``): the per-tick terms are added at
every tick of every step, a handful of numbers where interpreted code cost more than the
arithmetic. The weights and the terms' names stay in ``ubot_env.rewards`` (configuration,
plain Python).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from mypy_extensions import mypyc_attr

from ubot_env.rewards import REWARD_TERMS, RewardWeights


@mypyc_attr(serializable=True)  # pickles without calling __init__ (env copies)
class RewardAccumulator:
    """Sums the terms for ``n`` robots (``sign[i]``: +1 blue, −1 yellow) over one env step.

    The terms are rows of Python floats, not an array: a handful of numbers updated every
    tick, where numpy's cost per call is most of the work. Each update is the arithmetic
    numpy did, in its order (the mean square duty sums the wheels left to right).

    ``ball`` is the ball's (x, y) and ``robots`` the (n, 3) true poses, as the world gives
    them (arrays: typed Any, taken as they are)."""

    def __init__(self, weights: RewardWeights, sign: Any) -> None:
        self.weights: Any = weights.as_array()
        self.sign: Any = np.asarray(sign, dtype=np.float64)
        self._signs: list[float] = self.sign.tolist()
        self.terms: list[list[float]] = [[0.0] * len(REWARD_TERMS) for _ in self._signs]
        self._ball_x: Any = 0.0  # the ball's x as given (a numpy scalar from the world)
        self._dist: Any = np.zeros(len(self.sign))

    def anchor(self, ball: Any, robots: Any) -> None:
        """Start measuring from here (the step's start, or just after a restart)."""
        self._ball_x = ball[0]
        self._dist = np.hypot(robots[:, 0] - ball[0], robots[:, 1] - ball[1])

    def begin(self, ball: Any, robots: Any) -> None:
        for row in self.terms:
            for k in range(len(row)):
                row[k] = 0.0
        self.anchor(ball, robots)

    def tick(self, possession: list[float], duties: Any, tick_s: float) -> None:
        """Per-tick terms: possession and energy (``possession``: per robot, 1.0 while its
        ball sensor sees the ball; a list, read natively). Each update is written
        ``x = x + ...``: compiled, ``+=`` on a list's item is a generic in-place add."""
        terms = self.terms
        rows: list[list[float]] = duties.tolist()
        if not len(terms) == len(possession) == len(rows):
            raise ValueError(f"RewardAccumulator.tick: {len(terms)} robots, got "
                             f"{len(possession)} possessions and {len(rows)} duty rows")
        for i in range(len(terms)):
            row = terms[i]
            held: float = possession[i]
            row[3] = row[3] + held * tick_s
            wheels = rows[i]
            square = 0.0
            for duty in wheels:
                square += duty * duty
            # The mean square duty, as sum / n (np.mean's arithmetic).
            row[4] = row[4] - square / float(len(wheels)) * tick_s

    def goal(self, team_sign: float) -> None:
        """A goal by the team of sign ``team_sign`` (+1 blue, −1 yellow)."""
        for row, sign in zip(self.terms, self._signs, strict=True):
            row[0] = row[0] + (1.0 if sign == team_sign else -1.0)

    def close(self, ball: Any, robots: Any) -> None:
        """Shaping up to here (before a restart, or at the step's end)."""
        progress: float = float(ball[0] - self._ball_x)
        dist = np.hypot(robots[:, 0] - ball[0], robots[:, 1] - ball[1])
        closer: list[float] = (self._dist - dist).tolist()
        for row, sign, dc in zip(self.terms, self._signs, closer, strict=True):
            row[1] = row[1] + sign * progress
            row[2] = row[2] + dc

    def rewards(self) -> np.ndarray:
        result: np.ndarray = np.array(self.terms) @ self.weights
        return result

    def term_dicts(self) -> list[dict[str, float]]:
        return [dict(zip(REWARD_TERMS, row, strict=True)) for row in self.terms]
