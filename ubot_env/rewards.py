"""The 2v2 env's reward: named terms from the truth, weighted in config, each reported in ``info``.

Every term is computed per agent per env step from the true world (rewards
may use the truth; observations may not). The reward is the weighted sum;
``info[agent]["reward_terms"]`` holds each term's unweighted value so a user
can see why a policy learned what it did.

| term | per step, for one robot | team-shared |
| --- | --- | --- |
| ``goal`` | +1 per goal its team scored, −1 per goal conceded | yes |
| ``ball_progress`` | m the ball moved toward the opponent goal (team-frame x) | yes |
| ``robot_to_ball`` | m this robot came closer to the ball | no |
| ``possession`` | s its ball sensor saw the ball | no |
| ``energy`` | −(mean squared motor duty × s): the battery it used | no |

Restarts teleport the ball and robots; the shaping terms skip those jumps.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from controllers.param_checks import require_finite

REWARD_TERMS = ("goal", "ball_progress", "robot_to_ball", "possession", "energy")


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the terms (reward = Σ weight · term). Defaults: goals dominate; the
    shaping terms are worth a few tenths over a purposeful attack."""

    goal: float = 10.0  # per goal
    ball_progress: float = 1.0  # per m toward the opponent goal
    robot_to_ball: float = 0.2  # per m closer
    possession: float = 0.2  # per s with the ball in the mouth
    energy: float = 0.01  # per (duty² · s)

    def __post_init__(self) -> None:
        require_finite(self, *(f.name for f in fields(self)))

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, name) for name in REWARD_TERMS])


class RewardAccumulator:
    """Sums the terms for ``n`` robots (``sign[i]``: +1 blue, −1 yellow) over one env step.

    The terms are rows of Python floats, not an array: a handful of numbers updated every
    tick, where numpy's cost per call is most of the work. Each update is the arithmetic
    numpy did, in its order (the mean square duty sums the wheels left to right)."""

    def __init__(self, weights: RewardWeights, sign: np.ndarray) -> None:
        self.weights = weights.as_array()
        self.sign = np.asarray(sign, dtype=np.float64)
        self._signs = self.sign.tolist()
        self.terms = [[0.0] * len(REWARD_TERMS) for _ in self._signs]
        self._ball_x = 0.0
        self._dist = np.zeros(len(self.sign))

    def anchor(self, ball: tuple[float, float], robots: np.ndarray) -> None:
        """Start measuring from here (the step's start, or just after a restart)."""
        self._ball_x = ball[0]
        self._dist = np.hypot(robots[:, 0] - ball[0], robots[:, 1] - ball[1])

    def begin(self, ball: tuple[float, float], robots: np.ndarray) -> None:
        for row in self.terms:
            row[:] = (0.0,) * len(row)
        self.anchor(ball, robots)

    def tick(self, possession: Sequence[float], duties: np.ndarray, tick_s: float) -> None:
        """Per-tick terms: possession and energy."""
        for row, held, wheels in zip(self.terms, possession, duties.tolist(), strict=True):
            row[3] += held * tick_s
            square = 0.0
            for duty in wheels:
                square += duty * duty
            # The mean square duty, as sum / n (np.mean's arithmetic).
            row[4] -= square / len(wheels) * tick_s

    def goal(self, team_sign: float) -> None:
        """A goal by the team of sign ``team_sign`` (+1 blue, −1 yellow)."""
        for row, sign in zip(self.terms, self._signs, strict=True):
            row[0] += 1.0 if sign == team_sign else -1.0

    def close(self, ball: tuple[float, float], robots: np.ndarray) -> None:
        """Shaping up to here (before a restart, or at the step's end)."""
        progress = float(ball[0] - self._ball_x)
        dist = np.hypot(robots[:, 0] - ball[0], robots[:, 1] - ball[1])
        closer = (self._dist - dist).tolist()
        for row, sign, dc in zip(self.terms, self._signs, closer, strict=True):
            row[1] += sign * progress
            row[2] += dc

    def rewards(self) -> np.ndarray:
        return np.array(self.terms) @ self.weights

    def term_dicts(self) -> list[dict[str, float]]:
        return [dict(zip(REWARD_TERMS, row, strict=True)) for row in self.terms]
