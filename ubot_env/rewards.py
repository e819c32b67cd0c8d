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

Restarts teleport the ball and robots; the shaping terms skip those jumps. The sums over
a step are ``ubot_env.reward_sums.RewardAccumulator``'s (compiled with mypyc: it adds the
per-tick terms at every tick).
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
