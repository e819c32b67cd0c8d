"""The training run's SB3 callbacks, each given what it needs explicitly (and tested alone).

``agents.training.make_callbacks`` builds the run's list from a ``TrainConfig``:

* :class:`RewardTerms`: reward terms (mean per robot-step), goals and match results, logged.
* :class:`UpdateThreads`: torch threads by phase (collecting, then updating).
* :class:`Opponents`: curriculum and league, the next opponent of each match between rollouts.
* :class:`CriticWarmup`: the actor frozen for the first rollouts (and again when a stage asks).
* :class:`Stages`: the run's stages, each begun at the first rollout after its step.
* :class:`Evaluation`: every so many steps, matches against the baseline; the best kept.
* :class:`Checkpoints`: every so many steps, a policy file ``--resume`` goes on from.

This module imports stable-baselines3 (and so torch); ``agents.training`` imports it only
when a run starts, so a config is checked without either.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from ubot_env.rewards import REWARD_TERMS

RECENT_MATCHES = 50  # the training matches the logged score rate and goals average over
Save = Callable[[Any, Path], Path]  # (model, path) -> the policy file written


class RewardTerms(BaseCallback):
    """Reward terms (mean per robot-step), goals and match results to the logger."""

    def _on_training_start(self) -> None:
        self.terms = np.zeros(len(REWARD_TERMS))
        self.count = 0
        self.results: list[int] = []
        self.goals: list[tuple[int, int]] = []

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        for info, done in zip(infos, dones, strict=True):
            self.terms += info["reward_terms"]
            self.count += 1
            if done and info.get("robot") == 0:
                scored, conceded = info["score"]
                self.goals.append((scored, conceded))
                self.results.append(int(np.sign(scored - conceded)))
        return True

    def _on_rollout_end(self) -> None:
        if self.count:
            for name, value in zip(REWARD_TERMS, self.terms / self.count, strict=True):
                self.logger.record(f"reward_terms/{name}", float(value))
        if self.results:
            recent = self.results[-RECENT_MATCHES:]
            self.logger.record("train_matches/score_rate",
                               float(np.mean([(r + 1) / 2 for r in recent])))
            goals = np.array(self.goals[-RECENT_MATCHES:], float)
            self.logger.record("train_matches/goals_for", float(goals[:, 0].mean()))
            self.logger.record("train_matches/goals_against", float(goals[:, 1].mean()))
            self.logger.record("train_matches/played", len(self.results))
        self.terms[:] = 0.0
        self.count = 0


class UpdateThreads(BaseCallback):
    """Torch threads by phase: ``rollout`` while the match processes collect (they need the
    cores), ``update`` for the gradient steps, while they wait (docs/training.md)."""

    def __init__(self, rollout: int, update: int) -> None:
        super().__init__()
        self.rollout, self.update = rollout, update

    def _on_rollout_start(self) -> None:
        import torch

        torch.set_num_threads(self.rollout)

    def _on_rollout_end(self) -> None:
        import torch

        torch.set_num_threads(self.update)

    def _on_step(self) -> bool:
        return True


class CriticWarmup(BaseCallback):
    """Freeze the actor for the first ``rollouts`` rollouts so the critic learns the prior's
    values before the policy moves on its advantages."""

    ACTOR = ("action_net", "mlp_extractor.policy_net", "log_std")  # SB3's parameter names

    def __init__(self, rollouts: int) -> None:
        super().__init__()
        self.left = rollouts
        self.frozen: list = []

    def _on_training_start(self) -> None:
        self.start(self.left)

    def start(self, rollouts: int) -> None:
        """Freeze the actor for the next ``rollouts`` rollouts' updates."""
        self.left = rollouts
        if self.left > 0 and not self.frozen:
            self.frozen = [p for name, p in self.model.policy.named_parameters()
                           if name.startswith(self.ACTOR)]
            for p in self.frozen:
                p.requires_grad_(False)

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        # Called before the update that follows this rollout: count it, and release the
        # actor after the last warm-up update.
        if self.left > 0:
            self.left -= 1
            self.logger.record("train/critic_warmup_left", self.left)
        elif self.frozen:
            for p in self.frozen:
                p.requires_grad_(True)
            self.frozen = []


def _next_multiple(step: int, every: int) -> int:
    return (step // every + 1) * every


class Opponents(BaseCallback):
    """Curriculum and league: sets each match's next opponent between rollouts.

    Args:
        opponent_at: the curriculum's (or the fixed) opponent at a step.
        n_envs: matches; match ``k``'s first robot is env index ``robots_per_match · k``.
        league_dir: where snapshots go (``snapshot_<step>.zip``), and the league comes from.
        league_every: steps between snapshots (0: no league).
        league_share: the chance that a match plays a league member instead.
        league_size: the newest snapshots kept in play.
        seed: the opponent draws' generator.
        start_step: the step a resumed run goes on from.
        save: writes the model as a policy file.
    """

    def __init__(self, opponent_at: Callable[[int], str], *, n_envs: int, robots_per_match: int,
                 league_dir: Path, league_every: int, league_share: float, league_size: int,
                 seed: int, start_step: int, save: Save) -> None:
        super().__init__()
        self.opponent_at, self.n_envs, self.robots_per_match = opponent_at, n_envs, \
            robots_per_match
        self.league_dir, self.league_every = Path(league_dir), league_every
        self.league_share, self.league_size, self.save = league_share, league_size, save
        self.league: list[str] = sorted(str(p) for p in self.league_dir.glob("*.zip")
                                        if not p.name.startswith("."))
        self.next_snapshot = _next_multiple(start_step, league_every) if league_every else None
        self.rng = np.random.default_rng(seed)
        self.current: list[str] = []

    def _on_training_start(self) -> None:
        self._assign()

    def _assign(self) -> None:
        step = self.num_timesteps
        choices = []
        for _ in range(self.n_envs):
            if self.league and self.rng.random() < self.league_share:
                choices.append(self.league[int(self.rng.integers(len(self.league)))])
            else:
                choices.append(self.opponent_at(step))
        if choices != self.current:
            for k, choice in enumerate(choices):
                self.training_env.env_method("set_opponent", choice,
                                             indices=[self.robots_per_match * k])
            self.current = choices
        names = [Path(c).stem if c.endswith(".zip") else c for c in choices]
        self.logger.record("opponents/league_size", len(self.league))
        self.logger.record("opponents/baseline_share",
                           float(np.mean([n == "baseline" for n in names])))

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        if self.next_snapshot is not None and self.num_timesteps >= self.next_snapshot:
            path = self.league_dir / f"snapshot_{self.num_timesteps:010d}.zip"
            self.save(self.model, path)
            self.league = (self.league + [str(path)])[-self.league_size:]
            self.next_snapshot += self.league_every
        self._assign()


class Stages(BaseCallback):
    """The run's stages (``TrainConfig.stages``): a stage begins at the first rollout that
    starts at or after its ``at``. It sets the learning rate, and the evaluations' cadence
    and size, from then on (``evaluation.follow``); once, it sets the exploration noise anew
    (``log_std_init``), gives the policy a fresh optimizer (``reset_optimizer``) and
    freezes the actor for ``critic_warmup_rollouts`` rollouts (``warmup.start``).

    Args:
        stages: the stage tables, in step order.
        done: how many had begun before this (a resumed run's checkpoint says).
        settings: the run's settings with the first ``k`` stages' on top, for ``k``.
        warmup: the critic warm-up to restart (a new one is added to the model if None).
        evaluation: the evaluations, if the run has them.
    """

    def __init__(self, stages: list[dict], *, done: int,
                 settings: Callable[[int], Any], warmup: CriticWarmup,
                 evaluation: Evaluation | None) -> None:
        super().__init__()
        self.stages, self.done, self.settings = list(stages), done, settings
        self.warmup, self.evaluation = warmup, evaluation

    def _on_training_start(self) -> None:
        self.model.stages_done = self.done  # saved with the model, read by a checkpoint
        if self.done:  # a resumed run: the settings of the stages it had begun
            self._settle(self.stages[self.done - 1]["at"])

    def _on_rollout_start(self) -> None:
        while self.done < len(self.stages) and \
                self.num_timesteps >= self.stages[self.done]["at"]:
            self._begin(self.stages[self.done])

    def _begin(self, stage: dict) -> None:
        import torch

        self.done += 1
        self.model.stages_done = self.done
        policy = self.model.policy
        if "log_std_init" in stage:
            with torch.no_grad():
                policy.log_std.copy_(torch.as_tensor(
                    np.broadcast_to(stage["log_std_init"], policy.log_std.shape).copy(),
                    dtype=policy.log_std.dtype))
        if stage.get("reset_optimizer"):
            policy.optimizer = policy.optimizer_class(
                policy.parameters(), lr=policy.optimizer.param_groups[0]["lr"],
                **policy.optimizer_kwargs)
        self._settle(stage["at"])
        if stage.get("critic_warmup_rollouts"):
            self.warmup.start(stage["critic_warmup_rollouts"])
        self.logger.record("train/stage", self.done)

    def _settle(self, since: int) -> None:
        """The learning rate and the evaluations as the stages begun so far say."""
        from stable_baselines3.common.utils import FloatSchedule

        settings = self.settings(self.done)
        self.model.learning_rate = settings.learning_rate
        self.model.lr_schedule = FloatSchedule(settings.learning_rate)
        if self.evaluation is not None:
            self.evaluation.follow(settings, since=since, now=self.num_timesteps)

    def _on_step(self) -> bool:
        return True


class Evaluation(BaseCallback):
    """Every ``every`` steps: ``evaluate`` the policy (saved as ``out/latest.zip``), log it,
    keep the history in ``out/evaluations.json`` and the best as ``out/best.zip``. A resumed
    run keeps its own history up to ``start_step`` (what came after is played again).
    ``opponent`` names whom ``evaluate`` plays, for the log (``eval_vs_<opponent>/...``)."""

    def __init__(self, evaluate: Callable[[Path], Any], *, every: int, out: Path,
                 start_step: int, save: Save,
                 write_json: Callable[[Path, object], None], opponent: str = "baseline") -> None:
        super().__init__()
        self.evaluate, self.every, self.out = evaluate, every, Path(out)
        self.settings: Any = None  # a stage's settings, once one has begun (follow)
        # a policy file is named by its stem in the log's tag
        self.opponent = Path(opponent).stem if opponent.endswith(".zip") else opponent
        self.save, self.write_json = save, write_json
        self.next_eval = _next_multiple(start_step, every) if every else math.inf
        self.best = -math.inf
        self.history: list[dict] = []
        self.started = time.perf_counter()
        history_file = self.out / "evaluations.json"
        if history_file.exists():
            self.history = [h for h in json.loads(history_file.read_text())
                            if h["step"] <= start_step]
            self.best = max((h["score_rate"] for h in self.history), default=-math.inf)

    def follow(self, settings: Any, *, since: int, now: int) -> None:
        """From now on, evaluate as ``settings`` say (``eval_every``, ``eval_matches``), every
        ``eval_every`` steps counted from ``since`` (the stage's first step)."""
        self.settings, self.every = settings, settings.eval_every
        self.next_eval = since + (max(0, now - since) // self.every + 1) * self.every \
            if self.every else math.inf

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        if self.num_timesteps < self.next_eval:
            return
        self.next_eval += self.every
        summary = self.evaluate(self.save(self.model, self.out / "latest.zip"),
                                *([self.settings] if self.settings is not None else []))
        overall = summary.overall
        row = {"step": int(self.num_timesteps), "opponent": self.opponent,
               "score_rate": overall.score_rate,
               "win_rate": overall.win_rate, "goals_for": overall.goals_for_per_match,
               "goals_against": overall.goals_against_per_match,
               "score_interval": list(summary.score_interval),
               "wall_s": round(time.perf_counter() - self.started, 1)}
        self.history.append(row)
        self.write_json(self.out / "evaluations.json", self.history)
        for key in ("score_rate", "win_rate", "goals_for", "goals_against"):
            self.logger.record(f"eval_vs_{self.opponent}/{key}", row[key])
        if overall.score_rate > self.best:
            self.best = overall.score_rate
            self.save(self.model, self.out / "best.zip")


class Checkpoints(BaseCallback):
    """Every ``every`` steps, ``save_checkpoint(model)``: a policy file (whole or absent) that
    ``--resume`` goes on from."""

    def __init__(self, save_checkpoint: Callable[[Any], Path], *, every: int,
                 start_step: int) -> None:
        super().__init__()
        self.save_checkpoint, self.every = save_checkpoint, every
        self.next = _next_multiple(start_step, every)

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next:
            self.save_checkpoint(self.model)
            while self.next <= self.num_timesteps:
                self.next += self.every
        return True
