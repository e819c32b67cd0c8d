"""Single-agent gymnasium views of the 2v2 match: one robot learns, the other three are played.

``UbotSoccerSingle`` wraps ``UbotSoccer2v2``: the learner is one agent
(``blue_0`` by default), and ``others`` — any callable from the other agents'
observations to their actions, e.g. a team policy's ``act`` merged for both
teams — plays the rest; by default they hold still where the referee puts
them. Spaces, reward and episode end are the learner's own in the 2v2 env;
``info`` is its 2v2 info.

Registered ids (``import ubot_env`` registers them):

| id | what |
| --- | --- |
| ``UbotSoccerSingle-v0`` | the full match (120 s, play on after goals), learner ``blue_0`` |
| ``UbotSoccerScore-v0`` | score against still robots: a goal ends the episode, 30 s limit |
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np

from ubot_env.referee import MatchRules
from ubot_env.soccer import AGENTS, UbotSoccer2v2

OthersPolicy = Callable[[dict[str, np.ndarray]], dict[str, np.ndarray]]


class UbotSoccerSingle(gymnasium.Env):
    """One agent of ``UbotSoccer2v2`` as a gymnasium env (see the module docstring).

    Args:
        render_mode: None, "human" or "rgb_array".
        agent: which of ``blue_0, blue_1, yellow_0, yellow_1`` learns.
        others: the other agents' policy (observations dict → actions dict);
            None: they hold still.
        **env_kwargs: passed to ``UbotSoccer2v2`` (rules, vision, reward weights...).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, agent: str = "blue_0",
                 others: OthersPolicy | None = None, **env_kwargs: Any) -> None:
        if agent not in AGENTS:
            raise ValueError(f"unknown agent {agent!r}; the agents are {', '.join(AGENTS)}")
        if others is not None and not callable(others):
            raise TypeError(f"others must be a callable (got {type(others).__name__})")
        self.match = UbotSoccer2v2(render_mode=render_mode, **env_kwargs)
        self.agent = agent
        self.others = others
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.match.metadata["render_fps"]}
        self.observation_space = self.match.observation_space(agent)
        self.action_space = self.match.action_space(agent)
        self._others_obs: dict[str, np.ndarray] = {}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # The match owns the one generator; a seed reaches it unchanged.
        obs, infos = self.match.reset(seed=seed, options=options)
        self.np_random = self.match.np_random
        self._others_obs = {a: o for a, o in obs.items() if a != self.agent}
        return obs[self.agent], infos[self.agent]

    def step(self, action: Any):
        actions = dict(self.others(self._others_obs)) if self.others is not None else {}
        if self.agent in actions:
            raise ValueError(f"others returned an action for the learner {self.agent}")
        actions[self.agent] = action
        obs, rewards, terminated, truncated, infos = self.match.step(actions)
        self._others_obs = {a: o for a, o in obs.items() if a != self.agent}
        a = self.agent
        return obs[a], rewards[a], terminated[a], truncated[a], infos[a]

    def render(self):
        return self.match.render()

    def close(self) -> None:
        self.match.close()


def score_rules() -> MatchRules:
    """``UbotSoccerScore-v0``: a goal ends the episode; 30 s to score one."""
    return MatchRules(duration_s=30.0, goal_ends_episode=True)


def make_score_env(**kwargs: Any) -> UbotSoccerSingle:
    kwargs.setdefault("rules", score_rules())
    return UbotSoccerSingle(**kwargs)
