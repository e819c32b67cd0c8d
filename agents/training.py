"""Training a team strategy with stable-baselines3: the config, the callbacks, the run.

``scripts/train_strategy.py`` is the command line over :func:`train`. One
:class:`TrainConfig` (a TOML file, flags on top) says everything a run needs,
and is saved beside its outputs, so a run can be repeated or resumed:

* **the algorithm** (``PPO`` by default; ``A2C``, ``SAC``, ``TD3`` too) and its
  hyper-parameters; the policy is an MLP shared by the team's two robots
  (``agents.training_env.SharedPolicyVecEnv``);
* **whom it plays**: a fixed opponent, a *curriculum* (opponents by training
  step, e.g. still → random → baseline), a *league* of its own snapshots
  mixed with the baseline, or *itself* (``opponent = "self"``: the shared policy
  plays all four robots, so each match step gives four robot-decisions);
* **what it starts from**: nothing; a *clone* of the baseline (behaviour
  cloning on its decisions in ``imitation_matches`` matches,
  ``agents.imitation``); or a *residual* on the baseline (the policy corrects
  the baseline's commands; its last layer starts at zero so step 0 plays the
  baseline exactly). Either can be followed by a critic warm-up that trains
  only the value function for the first rollouts;
* **what it logs**: TensorBoard scalars of every reward term per robot-step,
  goals for and against and the match results seen in training, and a
  periodic evaluation against the baseline (``agents.match_runner``), which
  also keeps the best policy so far;
* checkpoints every ``checkpoint_every`` steps, resumable (``resume``).

A "step" here is one robot-decision (what SB3 counts): each env step of a
match gives two, one per learning robot.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common import callbacks as cb

from agents.learned import POLICY_INFO_KEY, load_model, save_policy
from agents.training_env import PRIORS, RESIDUAL_SCALE, SELF_PLAY, make_team_vec_env
from ubot_env.rewards import REWARD_TERMS, RewardWeights

ALGORITHMS = ("PPO", "A2C", "SAC", "TD3")
ON_POLICY = ("PPO", "A2C")


@dataclass
class TrainConfig:
    """Everything one training run needs (see the module docstring); TOML keys are the
    field names."""

    algorithm: str = "PPO"
    total_steps: int = 2_000_000  # robot-decisions
    n_envs: int = 4  # matches played at once (one process each)
    seed: int = 0
    vision: str = "ssl"
    match_s: float = 120.0  # match length in training, s
    # whom it plays: a team for make_team, "self" (self-play: it plays both teams, four
    # robot-decisions a step), or a curriculum [[until_step, team], ...]
    opponent: str = "baseline"
    curriculum: list = field(default_factory=list)
    # self-play: every league_every steps a snapshot joins the league (at most league_size);
    # each opponent change draws a snapshot with probability league_share, else `opponent`
    league_every: int = 0
    league_size: int = 5
    league_share: float = 0.5
    # what it starts from
    prior: str | None = None  # "baseline": learn a residual on the baseline's commands
    residual_scale: list = field(default_factory=lambda: list(RESIDUAL_SCALE))
    critic_warmup_rollouts: int = 0  # rollouts that train only the value function
    # or a clone: before RL, fit the actor to the baseline's decisions in this many matches
    imitation_matches: int = 0
    imitation_epochs: int = 20
    # reward weights, RewardWeights' field names
    reward: dict = field(default_factory=dict)
    # the network and the algorithm
    net_arch: list = field(default_factory=lambda: [256, 256])
    log_std_init: float = -1.0
    learning_rate: float = 3e-4
    n_steps: int = 512  # per robot per rollout (on-policy)
    batch_size: int = 1024
    n_epochs: int = 5
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: float | None = None
    # logging, evaluation, checkpoints
    eval_every: int = 500_000  # steps; 0: never
    eval_matches: int = 20
    eval_workers: int = 2
    checkpoint_every: int = 500_000
    torch_threads: int = 1  # while the match workers collect: they have the cores
    update_threads: int = 2  # while they wait for the gradient steps (2 cores here)

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm must be one of {ALGORITHMS} (got {self.algorithm!r})")
        for name in ("total_steps", "n_envs", "n_steps", "batch_size", "n_epochs",
                     "eval_matches", "eval_workers", "league_size", "torch_threads",
                     "update_threads"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"TrainConfig {name} must be a positive integer (got {value!r})")
        for name in ("eval_every", "checkpoint_every", "league_every", "critic_warmup_rollouts",
                     "imitation_matches", "imitation_epochs"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 0:
                raise ValueError(f"TrainConfig {name} must be an integer >= 0 (got {value!r})")
        for name in ("match_s", "learning_rate", "clip_range", "max_grad_norm"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"TrainConfig {name} must be a finite number > 0 "
                                 f"(got {value!r})")
        if not 0 < self.gamma <= 1 or not 0 < self.gae_lambda <= 1:
            raise ValueError(f"TrainConfig gamma and gae_lambda must be in (0, 1] (got "
                             f"{self.gamma}, {self.gae_lambda})")
        if not 0 <= self.league_share <= 1:
            raise ValueError(f"TrainConfig league_share must be in [0, 1] (got "
                             f"{self.league_share})")
        if self.prior is not None and self.prior not in PRIORS:
            raise ValueError(f"TrainConfig prior must be None or one of {PRIORS} "
                             f"(got {self.prior!r})")
        if self.imitation_matches and (self.prior is not None or self.algorithm not in ON_POLICY):
            raise ValueError("TrainConfig imitation_matches needs an on-policy algorithm and no "
                             "prior (a residual already starts as the baseline)")
        unknown = set(self.reward) - set(REWARD_TERMS)
        if unknown:
            raise ValueError(f"TrainConfig reward: unknown terms {sorted(unknown)}; the terms "
                             f"are {', '.join(REWARD_TERMS)}")
        RewardWeights(**self.reward)  # validates the values
        for entry in self.curriculum:
            if (not isinstance(entry, list | tuple) or len(entry) != 2
                    or not isinstance(entry[0], int) or not isinstance(entry[1], str)):
                raise ValueError(f"TrainConfig curriculum entries are [until_step, team] "
                                 f"(got {entry!r})")
        if self.opponent == SELF_PLAY and (self.curriculum or self.league_every):
            raise ValueError("TrainConfig opponent 'self' plays itself: it takes no "
                             "curriculum and no league")
        robots = self.n_envs * self.robots_per_match
        if self.algorithm in ON_POLICY and self.batch_size > self.n_steps * robots:
            raise ValueError(f"TrainConfig batch_size {self.batch_size} exceeds a rollout "
                             f"({self.n_steps} steps × {robots} robots)")

    @property
    def robots_per_match(self) -> int:
        """Learning robots per match: 4 in self-play, else 2."""
        return 4 if self.opponent == SELF_PLAY else 2

    @classmethod
    def from_file(cls, path: str | Path, **overrides: Any) -> TrainConfig:
        """A TOML file (``[train]`` table or top level), then ``overrides`` on top."""
        data = tomllib.loads(Path(path).read_text())
        data = data.get("train", data)
        return cls.from_dict({**data, **overrides})

    @classmethod
    def from_dict(cls, data: dict) -> TrainConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown training settings {sorted(unknown)}; known: "
                             f"{', '.join(sorted(names))}")
        return cls(**data)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def opponent_at(self, step: int) -> str:
        """The opponent the curriculum (or the fixed setting) gives at ``step``."""
        for until, team in self.curriculum:
            if step < until:
                return team
        return self.opponent

    def env_kwargs(self) -> dict:
        from ubot_env.match import MatchRules

        return {"vision": self.vision, "rules": MatchRules(duration_s=self.match_s),
                "reward_weights": RewardWeights(**self.reward), "prior": self.prior,
                "residual_scale": tuple(self.residual_scale)}

    def policy_info(self) -> dict:
        """What goes into the policy file for ``LearnedTeam``."""
        return {"relative_targets": False, "decision_s": 0.1, "prior": self.prior,
                "residual_scale": list(self.residual_scale), "vision": self.vision,
                "trained_with": self.to_dict()}


# --- callbacks -----------------------------------------------------------------------------
class UpdateThreads(cb.BaseCallback):
    """Torch threads by phase: ``rollout`` while the match processes collect (they need
    the cores), ``update`` for the gradient steps, while they wait. On this 2-core
    machine, 1 then 2 takes self-play PPO from 2854 to 3040 robot-decisions/s."""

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


def make_callbacks(config: TrainConfig, out: Path, start_step: int = 0) -> list:
    """The run's SB3 callbacks (reward terms, warm-up, opponents, evaluation, checkpoints)."""

    class RewardTerms(cb.BaseCallback):
        """Reward terms (mean per robot-step), goals and match results to TensorBoard."""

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
                recent = self.results[-50:]
                self.logger.record("train_matches/score_rate",
                                   float(np.mean([(r + 1) / 2 for r in recent])))
                goals = np.array(self.goals[-50:], float)
                self.logger.record("train_matches/goals_for", float(goals[:, 0].mean()))
                self.logger.record("train_matches/goals_against", float(goals[:, 1].mean()))
                self.logger.record("train_matches/played", len(self.results))
            self.terms[:] = 0.0
            self.count = 0

    class CriticWarmup(cb.BaseCallback):
        """Freeze the actor for the first rollouts so the critic learns the prior's values
        before the policy moves on its advantages."""

        def __init__(self, rollouts: int) -> None:
            super().__init__()
            self.left = rollouts
            self.frozen: list = []

        def _on_training_start(self) -> None:
            if self.left > 0:
                policy = self.model.policy
                self.frozen = [p for name, p in policy.named_parameters()
                               if name.startswith(("action_net", "mlp_extractor.policy_net",
                                                   "log_std"))]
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

    class Opponents(cb.BaseCallback):
        """Curriculum and league: sets each match's next opponent between rollouts."""

        def __init__(self) -> None:
            super().__init__()
            self.league: list[str] = sorted(str(p) for p in (out / "league").glob("*.zip"))
            self.next_snapshot = (start_step // config.league_every + 1) * config.league_every \
                if config.league_every else None
            self.rng = np.random.default_rng(config.seed + 7)
            self.current: list[str] = []

        def _on_training_start(self) -> None:
            self._assign()

        def _assign(self) -> None:
            step = self.num_timesteps
            choices = []
            for _ in range(config.n_envs):
                if self.league and self.rng.random() < config.league_share:
                    choices.append(self.league[int(self.rng.integers(len(self.league)))])
                else:
                    choices.append(config.opponent_at(step))
            if choices != self.current:
                for k, choice in enumerate(choices):
                    self.training_env.env_method(
                        "set_opponent", choice, indices=[config.robots_per_match * k])
                self.current = choices
            names = [Path(c).stem if c.endswith(".zip") else c for c in choices]
            self.logger.record("opponents/league_size", len(self.league))
            self.logger.record("opponents/baseline_share",
                               float(np.mean([n == "baseline" for n in names])))

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            if self.next_snapshot is not None and self.num_timesteps >= self.next_snapshot:
                path = out / "league" / f"snapshot_{self.num_timesteps:010d}.zip"
                save_policy(self.model, path, **config.policy_info())
                self.league = (self.league + [str(path)])[-config.league_size:]
                self.next_snapshot += config.league_every
            self._assign()

    class Evaluation(cb.BaseCallback):
        """Every ``eval_every`` steps: matches against the baseline, logged; best kept."""

        def __init__(self) -> None:
            super().__init__()
            self.next_eval = (start_step // config.eval_every + 1) * config.eval_every
            self.best = -math.inf
            self.history: list[dict] = []
            self.started = time.perf_counter()
            history_file = out / "evaluations.json"
            if history_file.exists():
                self.history = json.loads(history_file.read_text())
                self.best = max((h["score_rate"] for h in self.history), default=-math.inf)

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            if self.num_timesteps < self.next_eval:
                return
            self.next_eval += config.eval_every
            path = save_policy(self.model, out / "latest.zip", **config.policy_info())
            summary = evaluate_policy(path, config)
            overall = summary.overall
            row = {"step": int(self.num_timesteps), "score_rate": overall.score_rate,
                   "win_rate": overall.win_rate, "goals_for": overall.goals_for_per_match,
                   "goals_against": overall.goals_against_per_match,
                   "score_interval": list(summary.score_interval),
                   "wall_s": round(time.perf_counter() - self.started, 1)}
            self.history.append(row)
            (out / "evaluations.json").write_text(json.dumps(self.history, indent=1))
            for key in ("score_rate", "win_rate", "goals_for", "goals_against"):
                self.logger.record(f"eval_vs_baseline/{key}", row[key])
            if overall.score_rate > self.best:
                self.best = overall.score_rate
                save_policy(self.model, out / "best.zip", **config.policy_info())

    callbacks: list = [RewardTerms(), UpdateThreads(config.torch_threads, config.update_threads)]
    if config.opponent != SELF_PLAY:  # in self-play the other team is the learner itself
        callbacks.append(Opponents())
    if config.critic_warmup_rollouts and start_step == 0:
        callbacks.append(CriticWarmup(config.critic_warmup_rollouts))
    if config.eval_every:
        callbacks.append(Evaluation())
    if config.checkpoint_every:
        callbacks.append(cb.CheckpointCallback(
            max(1, config.checkpoint_every // (config.n_envs * config.robots_per_match)),
            str(out / "checkpoints"),
            name_prefix="model"))
    return callbacks


def clone_baseline(model: Any, config: TrainConfig, out: Path) -> dict:
    """Behaviour cloning before RL: the actor fitted to the baseline's decisions."""
    from agents.imitation import clone_into, collect_demonstrations

    demos = collect_demonstrations(config.imitation_matches, seed=config.seed + 100_000,
                                   duration_s=config.match_s, workers=config.eval_workers,
                                   vision=config.vision)
    losses = clone_into(model.policy, demos, epochs=config.imitation_epochs, seed=config.seed)
    report = {"samples": len(demos), **losses}
    (out / "imitation.json").write_text(json.dumps(report, indent=1))
    return report


def evaluate_policy(path: str | Path, config: TrainConfig):
    """``config.eval_matches`` matches of the policy at ``path`` against the baseline."""
    from agents.match_runner import EvaluationConfig, evaluate

    run = evaluate(EvaluationConfig(policy=str(path), opponent="baseline",
                                    matches=config.eval_matches, seed=10_000,
                                    vision=config.vision, duration_s=config.match_s),
                   workers=config.eval_workers)
    return run.summary


# --- the run -------------------------------------------------------------------------------
def build_model(config: TrainConfig, env: Any, tensorboard: str | None):
    import stable_baselines3 as sb3
    import torch

    cls = getattr(sb3, config.algorithm)
    common = {"learning_rate": config.learning_rate, "gamma": config.gamma,
              "seed": config.seed, "device": "cpu", "tensorboard_log": tensorboard,
              "verbose": 0}
    if config.algorithm in ON_POLICY:
        policy_kwargs = {"net_arch": {"pi": list(config.net_arch), "vf": list(config.net_arch)},
                         "log_std_init": config.log_std_init, "activation_fn": torch.nn.Tanh}
        kwargs = {"n_steps": config.n_steps, "gae_lambda": config.gae_lambda,
                  "ent_coef": config.ent_coef, "vf_coef": config.vf_coef,
                  "max_grad_norm": config.max_grad_norm}
        if config.algorithm == "PPO":
            kwargs.update(batch_size=config.batch_size, n_epochs=config.n_epochs,
                          clip_range=config.clip_range, target_kl=config.target_kl)
    else:
        policy_kwargs = {"net_arch": list(config.net_arch)}
        kwargs = {"batch_size": config.batch_size}
    model = cls("MlpPolicy", env, policy_kwargs=policy_kwargs, **common, **kwargs)
    if config.prior is not None and config.algorithm in ON_POLICY:
        # A residual starts at zero: step 0 plays the prior exactly (plus exploration noise).
        with torch.no_grad():
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()
    return model


def train(config: TrainConfig, out: str | Path, resume: str | Path | None = None,
          progress_bar: bool = True) -> dict:
    """Run (or resume) a training run into ``out``; returns a summary of it.

    Writes ``config.toml``-equivalent ``config.json``, TensorBoard logs under
    ``tb/``, ``checkpoints/``, ``league/``, ``evaluations.json``, ``best.zip``
    and ``final.zip`` (policy files ``make_team`` plays).
    """
    import torch

    torch.set_num_threads(config.torch_threads)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(config.to_dict(), indent=1))
    from stable_baselines3.common.vec_env import VecMonitor

    # VecMonitor: SB3's own episode return and length per robot (rollout/ep_rew_mean)
    env = VecMonitor(make_team_vec_env(config.n_envs, opponent=config.opponent_at(0),
                                       seed=config.seed, **config.env_kwargs()))
    start = time.perf_counter()
    try:
        if resume is not None:
            model = load_model(resume)
            model.set_env(env)
            model.tensorboard_log = str(out / "tb")
            start_step = model.num_timesteps
        else:
            model = build_model(config, env, str(out / "tb"))
            start_step = 0
            if config.imitation_matches:
                clone_baseline(model, config, out)
        callbacks = make_callbacks(config, out, start_step)
        remaining = max(0, config.total_steps - start_step)
        model.learn(remaining, callback=callbacks, progress_bar=progress_bar,
                    reset_num_timesteps=resume is None, tb_log_name="run")
        wall = time.perf_counter() - start
        final = save_policy(model, out / "final.zip", **config.policy_info(),
                            steps=int(model.num_timesteps), wall_s=round(wall, 1))
    finally:
        env.close()
    summary = {"final": str(final), "steps": int(model.num_timesteps), "wall_s": wall,
               "steps_per_s": (model.num_timesteps - start_step) / wall if wall else None}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


__all__ = ["TrainConfig", "train", "build_model", "make_callbacks", "evaluate_policy",
           "POLICY_INFO_KEY"]
