"""What a trained team computes at play time exactly as in training, without SB3.

* :class:`ObservationScaler`: the env's observation into roughly [-1, 1], a fixed map (from
  the field's size and the observation's caps), so no running statistics have to travel
  with a trained policy.
* :class:`ResidualPrior`: the scripted team whose actions a residual policy corrects, and
  the residual's reach per action field.

``agents.training_env`` (training) and ``agents.learned`` (play) both use them, so the two
cannot drift; neither needs the other, nor the team registry.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from agents.baseline import BaselineTeam
from agents.team import TeamSpec
from teamserver.observation import AGE_CAP, OBSERVATION_FIELDS
from ubot_env.params import FieldParams

ROBOTS_PER_TEAM = 2
ACTION_SIZE = 6  # x, y, theta, kick, kick level, dribbler (teamserver.observation.ActionCodec)
PRIOR_FEATURES = ACTION_SIZE
# A residual's reach per action field (x, y, θ, kick, kick level, dribbler), in action units:
# ±0.1 is ±0.3 m along the field, ±0.2 m across it, ±18°; half the kick and dribbler range.
RESIDUAL_SCALE = (0.1, 0.1, 0.1, 0.5, 0.5, 0.5)
PRIOR_TEAMS = {"baseline": BaselineTeam}  # the scripted teams a residual can correct
PRIORS = tuple(PRIOR_TEAMS)


class ObservationScaler:
    """Observation → roughly [-1, 1], the same fixed map in training and play.

    Positions are divided by the walls' half sizes, velocities by typical top
    speeds (robot 2 m/s, ball 3 m/s: faster values read above 1), ages and the
    time since a restart by ``AGE_CAP`` (5 s), goals by 5.
    """

    ROBOT_SPEED = 2.0  # m/s; U-bot top speed is 1.9 (paper)
    BALL_SPEED = 3.0  # m/s; a level-9 kick gives 2.8 (paper Sec. 4)
    GOALS = 5.0  # goals

    def __init__(self, field: FieldParams) -> None:
        per_bound = {"x": field.wall_half_length, "y": field.wall_half_width, "unit": 1.0,
                     "robot_v": self.ROBOT_SPEED, "ball_v": self.BALL_SPEED, "age": AGE_CAP,
                     "flag": 1.0, "goals": self.GOALS, "fraction": 1.0}
        self.scale = np.array([per_bound[f.bound] for f in OBSERVATION_FIELDS], np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(obs, np.float32) / self.scale  # float32 / float32: float32


class ResidualPrior:
    """A scripted team whose actions a residual policy corrects (``TeamEnv(prior=...)`` and
    ``LearnedTeam`` share it, so training and play compute the same thing)."""

    def __init__(self, prior: str, scale: Sequence[float] = RESIDUAL_SCALE) -> None:
        if prior not in PRIORS:
            raise ValueError(f"prior must be one of {PRIORS} (got {prior!r})")
        scale = np.asarray(scale, np.float64)
        if scale.shape != (ACTION_SIZE,) or not np.all(np.isfinite(scale)) or np.any(scale < 0):
            raise ValueError(f"residual_scale must be {ACTION_SIZE} finite values >= 0 "
                             f"(got {scale.tolist()})")
        self.name, self.scale = prior, scale
        self.team = PRIOR_TEAMS[prior]()
        self._last = np.zeros((ROBOTS_PER_TEAM, ACTION_SIZE))

    def reset(self, spec: TeamSpec, seed: int | None) -> None:
        self.team.reset(spec, seed)
        self.agents = spec.agents

    def propose(self, observations: dict[str, np.ndarray]) -> np.ndarray:
        """The prior's actions for the team's two robots (rows in agent order); they are kept
        for :meth:`apply`."""
        chosen = self.team.act(observations)
        self._last = np.stack([np.asarray(chosen[a], np.float64) for a in self.agents])
        return self._last

    @staticmethod
    def features(scaled_obs: np.ndarray, proposal: np.ndarray) -> np.ndarray:
        return np.concatenate([scaled_obs, proposal.astype(np.float32)], axis=-1)

    def apply(self, correction: np.ndarray) -> np.ndarray:
        """The robots' actions: the last proposal moved by the correction (clipped to ±1)."""
        correction = np.clip(np.asarray(correction, np.float64), -1.0, 1.0)
        return np.clip(self._last + self.scale * correction, -1.0, 1.0)
