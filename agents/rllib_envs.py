"""The 2v2 match for Ray RLlib: two PettingZoo ``ParallelEnv`` s, each handed to RLlib through
RLlib's own ``ParallelPettingZooEnv`` (:func:`make_rllib_env`, registered by
``agents.rllib_training`` with ``ray.tune.registry.register_env``):

* ``mode="baseline"`` — :class:`LearningTeamEnv`: RLlib sees only the learning
  team's two robots, ``learner_0`` and ``learner_1`` (both mapped to the one
  shared policy ``MODULE_ID``); a frozen :class:`~agents.team.TeamPolicy`
  (the baseline, or any team ``make_team`` names: a league member) plays the
  other team inside the env. It is ``agents.training_env.TeamEnv`` (the SB3
  training env) split into its two robots, so the learner's colour is drawn
  each episode from the env's generator and each robot gets its own reward,
  exactly as in SB3 training.
* ``mode="selfplay"`` — :class:`SelfPlayEnv`: all four robots, all mapped to
  the one policy. That is sound because every observation is in its own
  team's frame (each team attacks +x).

Observations reach RLlib through the same fixed
:class:`~agents.residual.ObservationScaler` as SB3 policies. Infos are cut to what the
training callback reads (``team``, ``score`` from that robot's side, ``match_time_s``) to
keep RLlib's episodes light.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

from agents.rllib_team import MODULE_ID  # noqa: F401 (the policy these envs train)
from agents.training_env import ACTION_SIZE, ObservationScaler, TeamEnv
from ubot_env.referee import TEAMS, MatchRules
from ubot_env.rewards import RewardWeights
from ubot_env.soccer import AGENTS, UbotSoccer2v2

MODES = ("baseline", "selfplay")
LEARNER_AGENTS = ("learner_0", "learner_1")  # the learning team's robots, whatever its colour
ENV_NAME = "ubot_soccer_2v2_rllib"  # the name register_env gives make_rllib_env
ENV_CONFIG_KEYS = ("mode", "opponent", "team", "vision", "match_s", "reward", "decision_ticks")


def env_kwargs(env_config: dict) -> dict:
    """``UbotSoccer2v2`` settings from an RLlib ``env_config`` (plain values, so it pickles
    to every env runner in the cluster)."""
    unknown = set(env_config) - set(ENV_CONFIG_KEYS)
    if unknown:
        raise ValueError(f"unknown env_config keys {sorted(unknown)}; known: "
                         f"{', '.join(ENV_CONFIG_KEYS)}")
    return {"vision": env_config.get("vision", "ssl"),
            "rules": MatchRules(duration_s=float(env_config.get("match_s", 120.0))),
            "reward_weights": RewardWeights(**dict(env_config.get("reward", {}))),
            "decision_ticks": int(env_config.get("decision_ticks", 5))}


def _light_info(team: str, score: tuple[int, int], match_time_s: float) -> dict:
    return {"team": team, "score": score, "match_time_s": match_time_s}


class LearningTeamEnv(ParallelEnv):
    """The learning team's two robots (``learner_0``, ``learner_1``) against a frozen team.

    Args:
        opponent: the frozen team, a name for ``make_team`` (``"baseline"``, a
            policy file, an RLlib checkpoint folder) or a ``TeamPolicy``.
        team: the learner's colour, ``"blue"``, ``"yellow"`` or ``"random"``
            (drawn each episode from the env's generator).
        **kwargs: for ``UbotSoccer2v2``.

    Observation ``Box((49,))`` per robot, scaled by ``ObservationScaler``;
    action ``Box(-1, 1, (6,))``; each robot's own reward. ``info[agent]`` holds
    ``team`` (the learner's colour this episode), ``score`` (for, against)
    and ``match_time_s``.
    """

    metadata = {"name": "ubot_soccer_2v2_learning_team_v0", "is_parallelizable": True}

    def __init__(self, opponent: Any = "baseline", team: str = "random", **kwargs: Any) -> None:
        self.team_env = TeamEnv(opponent=opponent, team=team, scale_observations=True,
                                **kwargs)
        space = self.team_env.observation_space
        self._observation_space = gymnasium.spaces.Box(space.low[0], space.high[0],
                                                       dtype=np.float32)
        self._action_space = gymnasium.spaces.Box(-1.0, 1.0, (ACTION_SIZE,), dtype=np.float32)
        self.possible_agents = list(LEARNER_AGENTS)
        self.agents: list[str] = []

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._observation_space

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._action_space

    @property
    def team(self) -> str:
        """The learner's colour this episode."""
        return self.team_env.team

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, info = self.team_env.reset(seed=seed, options=options)
        self.agents = list(LEARNER_AGENTS)
        light = _light_info(info["team"], info["score"], info["match_time_s"])
        return ({a: obs[r] for r, a in enumerate(self.agents)},
                {a: dict(light) for a in self.agents})

    def step(self, actions: dict[str, np.ndarray]):
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"LearningTeamEnv.step: no action for {missing} (both learning "
                             "robots act every step)")
        obs, _, terminated, truncated, info = self.team_env.step(
            np.stack([np.asarray(actions[a], np.float32) for a in LEARNER_AGENTS]))
        agents = list(self.agents)
        if terminated or truncated:
            self.agents = []
        light = _light_info(info["team"], info["score"], info["match_time_s"])
        return ({a: obs[r] for r, a in enumerate(agents)},
                {a: float(info["agent_rewards"][r]) for r, a in enumerate(agents)},
                dict.fromkeys(agents, terminated), dict.fromkeys(agents, truncated),
                {a: dict(light) for a in agents})

    def close(self) -> None:
        self.team_env.close()


class SelfPlayEnv(ParallelEnv):
    """All four robots learn (one shared policy): ``UbotSoccer2v2`` with scaled observations
    and light infos (``score`` from each robot's own side)."""

    metadata = {"name": "ubot_soccer_2v2_selfplay_v0", "is_parallelizable": True}

    def __init__(self, **kwargs: Any) -> None:
        self.match = UbotSoccer2v2(**kwargs)
        self.scaler = ObservationScaler(self.match.field)
        space = self.match.observation_space(AGENTS[0])
        self._observation_space = gymnasium.spaces.Box(self.scaler(space.low),
                                                       self.scaler(space.high), dtype=np.float32)
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._observation_space

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        return self.match.action_space(agent)

    def _infos(self, infos: dict) -> dict:
        out = {}
        for agent, info in infos.items():
            team = agent.split("_")[0]
            blue, yellow = info["score"]
            out[agent] = _light_info(team, (blue, yellow) if team == TEAMS[0] else (yellow, blue),
                                     info["match_time_s"])
        return out

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, infos = self.match.reset(seed=seed, options=options)
        self.agents = list(self.match.agents)
        return {a: self.scaler(o) for a, o in obs.items()}, self._infos(infos)

    def step(self, actions: dict[str, np.ndarray]):
        obs, rewards, terminated, truncated, infos = self.match.step(actions)
        self.agents = list(self.match.agents)
        return ({a: self.scaler(o) for a, o in obs.items()}, rewards, terminated, truncated,
                self._infos(infos))

    def close(self) -> None:
        self.match.close()


def make_parallel_env(env_config: dict | None = None) -> ParallelEnv:
    """The PettingZoo env an ``env_config`` asks for (``mode`` in ``MODES``; ``opponent``
    and ``team`` for mode baseline; ``vision``, ``match_s``, ``reward``, ``decision_ticks``)."""
    env_config = dict(env_config or {})
    mode = env_config.get("mode", "baseline")
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES} (got {mode!r})")
    kwargs = env_kwargs(env_config)
    if mode == "selfplay":
        return SelfPlayEnv(**kwargs)
    return LearningTeamEnv(opponent=env_config.get("opponent", "baseline"),
                           team=env_config.get("team", "random"), **kwargs)


def make_rllib_env(env_config: dict | None = None):
    """:func:`make_parallel_env` in RLlib's ``ParallelPettingZooEnv`` (what ``register_env``
    gets; RLlib passes its ``EnvContext``, a dict)."""
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    return ParallelPettingZooEnv(make_parallel_env(dict(env_config or {})))


# --- playing a checkpoint ---------------------------------------------------------------------
