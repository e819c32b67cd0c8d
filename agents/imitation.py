"""A warm start for learning: the scripted baseline's decisions, cloned into a policy network.

Learning a 2v2 strategy from nothing takes far more samples than a laptop
gives in an afternoon. The standard shortcut (behaviour cloning, then
reinforcement learning from there; e.g. AlphaStar) is used here:

1. :func:`collect_demonstrations` plays matches and records, for every robot
   and decision, its observation (what the team server saw) and the action a
   :class:`~agents.baseline.BaselineTeam` chose for it. With a ``learner``
   policy file it records DAgger-style: the learner's team is driven by the
   learner (or, with probability ``beta``, by the baseline) while a shadow
   baseline labels every state the learner reached, so the clone also learns
   what to do where its own mistakes take it. The labels are in the learner's
   action codec (``relative_targets``); the baseline itself always plays with
   absolute targets, as it does when the clone is evaluated against it. Another
   ``teacher`` (the shipped ``trained`` residual, any policy file) takes the
   baseline's place, as labeller and as the other team: its commands are turned
   into the learner's codec from the robot's own reported pose.
2. :func:`clone_into` fits an SB3 actor-critic policy's mean action to those
   labels (mean squared error over the scaled observation), leaving its
   exploration noise to be set by the caller.

Only observations and the teacher's actions are used: the clone sees
nothing the teacher did not.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.baseline import BaselineTeam
from agents.registry import make_team
from agents.residual import ObservationScaler
from agents.team import TeamSpec, codec_wish
from teamserver.observation import ActionCodec, decode_observation
from ubot_env.referee import MatchRules
from ubot_env.soccer import UbotSoccer2v2


@dataclass
class Demonstrations:
    """Scaled observations (n × 49) and the baseline's actions for them (n × 6)."""

    observations: np.ndarray
    actions: np.ndarray

    def __len__(self) -> int:
        return len(self.observations)

    @classmethod
    def concatenate(cls, parts: list[Demonstrations]) -> Demonstrations:
        return cls(np.concatenate([p.observations for p in parts]),
                   np.concatenate([p.actions for p in parts]))

    def save(self, path) -> None:
        np.savez_compressed(path, observations=self.observations, actions=self.actions)

    @classmethod
    def load(cls, path) -> Demonstrations:
        with np.load(path) as data:
            return cls(data["observations"], data["actions"])


@dataclass
class _Match:
    """One demonstration match as both kinds of teacher start it: the env with absolute
    targets for every team (a team's own codec is set after), the learner's codec, and the
    colour the learner (if any) plays, drawn per match."""

    env: UbotSoccer2v2
    rng: np.random.Generator
    observations: dict
    scaler: ObservationScaler
    label_codec: tuple[bool, float]  # the learner's codec: relative targets?, their reach
    learner_team: str | None

    @classmethod
    def start(cls, seed: int, learner: str | None, duration_s: float,
              env_kwargs: dict) -> _Match:
        label_codec = (bool(env_kwargs.get("relative_targets", False)),
                       float(env_kwargs.get("relative_reach", 1.0)))
        env = UbotSoccer2v2(rules=MatchRules(duration_s=duration_s),
                            **{**env_kwargs, "relative_targets": False, "relative_reach": 1.0})
        rng = np.random.default_rng(seed)
        observations, _ = env.reset(seed=seed)
        learner_team = ("blue", "yellow")[int(rng.integers(2))] if learner else None
        return cls(env, rng, observations, ObservationScaler(env.field), label_codec,
                   learner_team)

    def player(self, learner: str | None, seed: int) -> Any:
        """The learner's team policy, reset for its colour (after the codecs are set)."""
        if not learner:
            return None
        player = make_team(learner)
        player.reset(TeamSpec.of(self.env, self.learner_team), seed)
        return player

    def play(self, decide: Any) -> Demonstrations:
        """Step the match to its end: ``decide(team, observations, obs_rows, act_rows)``
        gives the team's actions and appends its labelled samples."""
        obs_rows: list = []
        act_rows: list = []
        while self.env.agents:
            actions = {}
            for team in ("blue", "yellow"):
                mine = {a: o for a, o in self.observations.items() if a.startswith(team)}
                actions.update(decide(team, mine, obs_rows, act_rows))
            self.observations, *_ = self.env.step(actions)
        self.env.close()
        return Demonstrations(np.array(obs_rows, np.float32), np.array(act_rows, np.float32))


def _one_match(job: tuple) -> Demonstrations:
    seed, learner, beta, duration_s, env_kwargs, teacher = job
    from agents.training_env import _one_thread

    _one_thread()
    if teacher != "baseline":
        return _one_match_taught(seed, learner, beta, duration_s, env_kwargs, teacher)
    # The labels are in the learner's codec (env_kwargs' relative_targets, relative_reach);
    # a baseline plays with its own, absolute targets, as it does in the matches the
    # learner is evaluated in (teams read their actions per team).
    match = _Match.start(seed, learner, duration_s, env_kwargs)
    env, learner_team = match.env, match.learner_team
    labeller_codec = ActionCodec(env.field, *match.label_codec)
    # The learner (if any) plays one colour, drawn per match; the baseline the other. A
    # baseline instance labels every robot's states in the learner's codec; where a team's
    # own codec differs, another one (seeded the same) plays it.
    labellers, actors = {}, {}
    for k, team in enumerate(("blue", "yellow")):
        if team == learner_team:
            env.set_codec(team, *match.label_codec)
        spec = TeamSpec.of(env, team)
        labellers[team] = BaselineTeam()
        labellers[team].reset(dataclasses.replace(spec, codec=labeller_codec), seed * 2 + k)
        if spec.codec != labeller_codec:
            actors[team] = BaselineTeam()
            actors[team].reset(spec, seed * 2 + k)
    player = match.player(learner, seed)

    def decide(team: str, mine: dict, obs_rows: list, act_rows: list) -> dict:
        labels = labellers[team].act(mine)
        for agent in sorted(mine):
            obs_rows.append(match.scaler(mine[agent]))
            act_rows.append(np.asarray(labels[agent], np.float32))
        if team == learner_team and match.rng.random() >= beta:
            return player.act(mine)
        if team in actors:
            return actors[team].act(mine)
        return labels

    return match.play(decide)


def relabel(action: np.ndarray, observation: np.ndarray, teacher: ActionCodec,
            learner: ActionCodec) -> np.ndarray:
    """The teacher's ``action`` (read with its codec) as the learner's codec says it: a
    relative target is the offset from the robot's pose in its last status packet, the pose
    the env adds it to."""
    me = decode_observation(observation).me
    command = teacher.decode(np.asarray(action, np.float32))
    return learner.encode_absolute(command, (me.x, me.y, me.theta))


def _one_match_taught(seed: int, learner: str | None, beta: float, duration_s: float,
                      env_kwargs: dict, teacher: str) -> Demonstrations:
    """:func:`_one_match` with another teacher than the baseline (a policy file, the shipped
    ``trained`` residual): it plays with its own codec, and its labels are its commands
    turned into the learner's codec from the robot's own reported pose, as the env reads a
    relative target."""
    match = _Match.start(seed, learner, duration_s, env_kwargs)
    env, learner_team = match.env, match.learner_team
    learner_codec = ActionCodec(env.field, *match.label_codec)
    teachers = {team: make_team(teacher) for team in ("blue", "yellow")}
    teacher_codec = ActionCodec(env.field, *codec_wish(teachers["blue"]))
    for k, (team, taught) in enumerate(teachers.items()):
        env.set_codec(team, *(match.label_codec if team == learner_team
                              else codec_wish(taught)))
        taught.reset(dataclasses.replace(TeamSpec.of(env, team), codec=teacher_codec),
                     seed * 2 + k)
    player = match.player(learner, seed)

    def decide(team: str, mine: dict, obs_rows: list, act_rows: list) -> dict:
        said = teachers[team].act(mine)
        labels = {}
        for agent in sorted(mine):
            if agent not in said:
                continue  # the teacher sent this robot nothing: no label
            labels[agent] = relabel(said[agent], mine[agent], teacher_codec, learner_codec)
            obs_rows.append(match.scaler(mine[agent]))
            act_rows.append(labels[agent])
        if team != learner_team:
            return said
        if match.rng.random() >= beta:
            return player.act(mine)
        return labels

    return match.play(decide)


def collect_demonstrations(matches: int, seed: int = 0, learner: str | None = None,
                           beta: float = 0.0, duration_s: float = 120.0, workers: int = 2,
                           progress: Any = None, teacher: str = "baseline",
                           **env_kwargs: Any) -> Demonstrations:
    """Teacher-labelled samples from ``matches`` matches (see the module docstring); the
    teacher is the baseline, or any team ``make_team`` makes (the shipped ``trained``
    residual, a policy file), which plays with its own action codec.

    ``progress(done, total)`` is called as matches finish.
    """
    if matches < 1:
        raise ValueError(f"matches must be >= 1 (got {matches})")
    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta must be in [0, 1] (got {beta})")
    make_team(teacher)  # a teacher that cannot be made fails here, not in a worker
    jobs = [(seed + i, learner, beta, duration_s, env_kwargs, teacher) for i in range(matches)]
    parts: list[Demonstrations] = []
    if workers <= 1:
        for job in jobs:
            parts.append(_one_match(job))
            if progress:
                progress(len(parts), matches)
    else:
        with mp.get_context("forkserver").Pool(workers) as pool:
            for part in pool.imap(_one_match, jobs):
                parts.append(part)
                if progress:
                    progress(len(parts), matches)
    return Demonstrations.concatenate(parts)


def clone_into(policy: Any, demos: Demonstrations, epochs: int = 20, batch_size: int = 512,
               learning_rate: float = 1e-3, seed: int = 0, validation: float = 0.05,
               progress: Any = None) -> dict[str, float]:
    """Fit ``policy``'s mean action (an SB3 ``ActorCriticPolicy``) to the demonstrations.

    Trains the actor only (features, policy layers, action head) with Adam on the
    mean squared error; returns the final training and held-out losses.
    ``progress(epoch, epochs, train_loss, val_loss)`` is called after each epoch.
    """
    import torch

    gen = torch.Generator().manual_seed(seed)
    obs = torch.as_tensor(demos.observations)
    act = torch.as_tensor(np.clip(demos.actions, -1.0, 1.0))
    order = torch.randperm(len(obs), generator=gen)
    n_val = int(len(obs) * validation)
    val_idx, train_idx = order[:n_val], order[n_val:]
    actor = [p for name, p in policy.named_parameters()
             if not name.startswith(("value_net", "mlp_extractor.value_net", "log_std"))]
    optimiser = torch.optim.Adam(actor, lr=learning_rate)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, epochs)

    def mean_action(x: torch.Tensor) -> torch.Tensor:
        features = policy.extract_features(x, policy.pi_features_extractor)
        latent_pi = policy.mlp_extractor.forward_actor(features)
        return policy.action_net(latent_pi)

    policy.set_training_mode(True)
    train_loss = val_loss = float("nan")
    for epoch in range(epochs):
        perm = train_idx[torch.randperm(len(train_idx), generator=gen)]
        total = 0.0
        for start in range(0, len(perm), batch_size):
            idx = perm[start:start + batch_size]
            loss = torch.nn.functional.mse_loss(mean_action(obs[idx]), act[idx])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * len(idx)
        schedule.step()
        train_loss = total / max(1, len(perm))
        if n_val:
            with torch.no_grad():
                val_loss = float(torch.nn.functional.mse_loss(mean_action(obs[val_idx]),
                                                              act[val_idx]))
        if progress:
            progress(epoch + 1, epochs, train_loss, val_loss)
    policy.set_training_mode(False)
    return {"train_mse": train_loss, "val_mse": val_loss}
