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
    """Sums the terms for ``n`` robots (``sign[i]``: +1 blue, −1 yellow) over one env step."""

    def __init__(self, weights: RewardWeights, sign: np.ndarray) -> None:
        self.weights = weights.as_array()
        self.sign = np.asarray(sign, dtype=np.float64)
        self.terms = np.zeros((len(self.sign), len(REWARD_TERMS)))
        self._ball_x = 0.0
        self._dist = np.zeros(len(self.sign))

    def anchor(self, ball: tuple[float, float], robots: np.ndarray) -> None:
        """Start measuring from here (the step's start, or just after a restart)."""
        self._ball_x = ball[0]
        self._dist = np.hypot(robots[:, 0] - ball[0], robots[:, 1] - ball[1])

    def begin(self, ball: tuple[float, float], robots: np.ndarray) -> None:
        self.terms[:] = 0.0
        self.anchor(ball, robots)

    def tick(self, possession: np.ndarray, duties: np.ndarray, tick_s: float) -> None:
        """Per-tick terms: possession and energy."""
        self.terms[:, 3] += possession * tick_s
        # The mean square duty, as sum / n: np.mean's own arithmetic without its overhead.
        self.terms[:, 4] -= (duties * duties).sum(axis=1) / duties.shape[1] * tick_s

    def goal(self, team_sign: float) -> None:
        """A goal by the team of sign ``team_sign`` (+1 blue, −1 yellow)."""
        self.terms[:, 0] += np.where(self.sign == team_sign, 1.0, -1.0)

    def close(self, ball: tuple[float, float], robots: np.ndarray) -> None:
        """Shaping up to here (before a restart, or at the step's end)."""
        self.terms[:, 1] += self.sign * (ball[0] - self._ball_x)
        dist = np.hypot(robots[:, 0] - ball[0], robots[:, 1] - ball[1])
        self.terms[:, 2] += self._dist - dist

    def rewards(self) -> np.ndarray:
        return self.terms @ self.weights

    def term_dicts(self) -> list[dict[str, float]]:
        return [{name: float(v) for name, v in zip(REWARD_TERMS, row, strict=True)}
                for row in self.terms]
