"""The 2v2 match for Ray RLlib, and an RLlib checkpoint played as a ``TeamPolicy``.

Two PettingZoo ``ParallelEnv`` s, each handed to RLlib through RLlib's own
``ParallelPettingZooEnv`` (:func:`make_rllib_env`, registered by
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
:class:`~agents.training_env.ObservationScaler` as SB3 policies, so nothing
but the network travels with a checkpoint. Infos are cut to what the
training callback reads (``team``, ``score`` from that robot's side,
``match_time_s``) to keep RLlib's episodes light.

:class:`RllibTeam` restores the policy's ``RLModule`` from a checkpoint
folder (``RLModule.from_checkpoint``: no Ray cluster is started) and plays
its deterministic action (the Gaussian's mean, clipped to [-1, 1]) for both
robots as a batch of two. ``agents.team.make_team`` returns one for any
folder holding an RLlib checkpoint.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from pettingzoo import ParallelEnv

from agents.learned import check_match_fits
from agents.team import Actions, Observations, TeamSpec
from agents.training_env import ACTION_SIZE, ObservationScaler, TeamEnv
from ubot_env.match import TEAMS, MatchRules
from ubot_env.rewards import RewardWeights
from ubot_env.soccer import AGENTS, UbotSoccer2v2

MODES = ("baseline", "selfplay")
MODULE_ID = "learner"  # the one shared policy (RLModule id)
LEARNER_AGENTS = ("learner_0", "learner_1")  # the learning team's robots, whatever its colour
RLLIB_CHECKPOINT_FILE = "rllib_checkpoint.json"  # RLlib writes it at a checkpoint's top
POLICY_INFO_FILE = "ubot_policy.json"  # ours, beside it: what RllibTeam checks
RL_MODULE_DIR = Path("learner_group") / "learner" / "rl_module"  # the modules, inside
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
def is_rllib_checkpoint(path: str | Path) -> bool:
    """Whether ``path`` is a folder holding an RLlib checkpoint."""
    return (Path(path) / RLLIB_CHECKPOINT_FILE).is_file()


def write_policy_info(checkpoint: str | Path, **info: Any) -> Path:
    """Store beside an RLlib checkpoint what :class:`RllibTeam` checks (JSON-able values)."""
    path = Path(checkpoint) / POLICY_INFO_FILE
    path.write_text(json.dumps({"module_id": MODULE_ID, "relative_targets": False,
                                "decision_s": 0.1, "scaled_observations": True, **info},
                               indent=2) + "\n")
    return path


def read_policy_info(checkpoint: str | Path) -> dict:
    """The info :func:`write_policy_info` stored (``{}`` for a plain RLlib checkpoint)."""
    path = Path(checkpoint) / POLICY_INFO_FILE
    return json.loads(path.read_text()) if path.is_file() else {}


def rl_module_path(checkpoint: str | Path, module_id: str | None = None) -> Path:
    """The folder of one policy's ``RLModule`` inside an algorithm checkpoint: ``module_id``,
    else the one our info names, else the only module there."""
    checkpoint = Path(checkpoint)
    modules = checkpoint / RL_MODULE_DIR
    if module_id is None:
        module_id = read_policy_info(checkpoint).get("module_id")
    if module_id is None:
        found = sorted(p.name for p in modules.iterdir() if p.is_dir()) if modules.is_dir() else []
        if len(found) != 1:
            raise ValueError(f"{checkpoint}: name the policy to play, the checkpoint holds "
                             f"{found or 'no modules'}")
        module_id = found[0]
    path = modules / module_id
    if not path.is_dir():
        raise FileNotFoundError(f"{checkpoint}: no RLModule {module_id!r} at {path}")
    return path


class RllibTeam:
    """Plays an RLlib checkpoint: both robots through its shared ``RLModule``, deterministic
    (the action distribution's mean, clipped to [-1, 1])."""

    def __init__(self, checkpoint: str | Path, module_id: str | None = None) -> None:
        self.path = Path(checkpoint)
        if not is_rllib_checkpoint(self.path):
            raise FileNotFoundError(f"team {str(checkpoint)!r}: no RLlib checkpoint there "
                                    f"(no {RLLIB_CHECKPOINT_FILE})")
        try:
            import torch
            from ray.rllib.core.rl_module.rl_module import RLModule
        except ImportError as error:  # pragma: no cover - depends on the installed extras
            raise ImportError(f"playing {checkpoint} needs Ray RLlib: pip install "
                              f"'ubot-soccer[scale]' ({error})") from error
        self.info = read_policy_info(self.path)
        self.module = RLModule.from_checkpoint(rl_module_path(self.path, module_id))
        self.module.eval()
        self._torch = torch
        self._dist = self.module.get_inference_action_dist_cls()
        self.scaler: ObservationScaler | None = None
        self.scaled = bool(self.info.get("scaled_observations", True))

    def __repr__(self) -> str:
        return f"RllibTeam({str(self.path)!r})"

    def reset(self, spec: TeamSpec, seed: int | None = None) -> None:
        check_match_fits(self.info, spec, self.path)
        self.spec = spec
        self.scaler = ObservationScaler(spec.field)

    def act(self, observations: Observations) -> Actions:
        if self.scaler is None:
            raise RuntimeError("RllibTeam.act before reset(spec)")
        if not observations:
            return {}
        from ray.rllib.core.columns import Columns

        agents = sorted(observations)
        batch = np.stack([observations[a] for a in agents]).astype(np.float32)
        if self.scaled:
            batch = self.scaler(batch)
        torch = self._torch
        with torch.no_grad():
            out = self.module.forward_inference({Columns.OBS: torch.from_numpy(batch)})
            dist = self._dist.from_logits(out[Columns.ACTION_DIST_INPUTS])
            actions = dist.to_deterministic().sample().cpu().numpy()
        actions = np.clip(actions, -1.0, 1.0).astype(np.float32)
        return {a: actions[i] for i, a in enumerate(agents)}
