"""Training a team strategy with Ray RLlib's PPO, rollouts spread over a Ray cluster.

``ubot_cli/train_rllib.py`` is the command line over :func:`train`. One
:class:`RllibTrainConfig` says everything a run needs and is saved beside its
outputs (``config.json``). The run:

* starts a local Ray instance (``address=None``), or joins a running cluster
  (``address="HEAD:6379"``, or ``"auto"`` on a cluster machine);
* registers :func:`agents.rllib_envs.make_rllib_env` (RLlib's
  ``ParallelPettingZooEnv`` around our env) with ``register_env`` and builds
  PPO on RLlib's new API stack: ``num_env_runners`` env-runner actors, placed
  by Ray anywhere in the cluster, each stepping ``envs_per_runner`` matches
  and reserving ``cpus_per_runner`` CPUs; the learner runs in this process;
* maps every robot RLlib sees onto the one shared policy ``MODULE_ID``: the
  learning team's two robots against a frozen team (``mode="baseline"``), or
  all four robots (``mode="selfplay"``);
* saves an algorithm checkpoint every ``checkpoint_every`` iterations
  (``checkpoints/iter_NNNNN/``) and at the end (``final/``), each with the
  ``ubot_policy.json`` that :class:`~agents.rllib_team.RllibTeam` reads, so a
  checkpoint folder plays wherever a team is named;
* reports each iteration (:class:`IterationReport`): env steps and
  robot-decisions sampled, their rate over the iteration's wall time (sampling
  and learning), the mean episode return and, from the training matches,
  goals and the score rate.

A robot-decision is what SB3 counts as a step (``agents.training``): each env
step gives one per learning robot, two against a frozen team, four in
self-play. ``train_batch`` is counted in env steps (RLlib's default).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import ray
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.tune.registry import register_env

from agents.rllib_envs import ENV_NAME, LEARNER_AGENTS, MODES, make_rllib_env
from agents.rllib_team import MODULE_ID, write_policy_info
from ubot_env.rewards import REWARD_TERMS, RewardWeights

FINAL_DIR = "final"


class ClusterTooSmall(ValueError):
    """The env runners ask for more CPUs than the Ray cluster has (Ray would wait forever)."""


@dataclass
class RllibTrainConfig:
    """One RLlib training run (see the module docstring); JSON keys are the field names."""

    mode: str = "baseline"  # baseline: learn against `opponent`; selfplay: all four learn
    opponent: str = "baseline"  # the frozen team in mode baseline (make_team: name, file, folder)
    team: str = "random"  # the learner's colour in mode baseline, drawn each episode
    iterations: int | None = 100  # PPO iterations at most; None: until total_steps
    total_steps: int | None = None  # robot-decisions (SB3's steps) at most; None: no limit
    seed: int = 0
    vision: str = "ssl"
    match_s: float = 120.0  # match length in training, s
    reward: dict = field(default_factory=dict)  # RewardWeights' field names
    # where rollouts run
    num_env_runners: int = 1  # env-runner actors (0: sample in this process)
    envs_per_runner: int = 1  # matches each runner steps at once
    cpus_per_runner: int = 1  # CPUs each runner reserves
    # PPO
    train_batch: int = 2048  # env steps per iteration
    minibatch: int = 512
    num_epochs: int = 5
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_param: float = 0.2
    entropy_coeff: float = 0.0
    vf_loss_coeff: float = 0.5
    grad_clip: float = 0.5
    net_arch: list = field(default_factory=lambda: [256, 256])
    checkpoint_every: int = 10  # iterations; 0: only the final checkpoint

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"RllibTrainConfig mode must be one of {MODES} (got {self.mode!r})")
        if self.team not in ("blue", "yellow", "random"):
            raise ValueError(f"RllibTrainConfig team must be blue, yellow or random "
                             f"(got {self.team!r})")
        for name in ("envs_per_runner", "cpus_per_runner", "train_batch",
                     "minibatch", "num_epochs"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"RllibTrainConfig {name} must be a positive integer "
                                 f"(got {value!r})")
        for name in ("num_env_runners", "checkpoint_every", "seed"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise ValueError(f"RllibTrainConfig {name} must be an integer >= 0 "
                                 f"(got {value!r})")
        for name in ("iterations", "total_steps"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, int) or isinstance(value, bool)
                                      or value < 1):
                raise ValueError(f"RllibTrainConfig {name} must be None or an integer >= 1 "
                                 f"(got {value!r})")
        if self.iterations is None and self.total_steps is None:
            raise ValueError("RllibTrainConfig needs iterations or total_steps (or both) to "
                             "know when to stop")
        for name in ("match_s", "learning_rate", "clip_param", "grad_clip"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"RllibTrainConfig {name} must be a finite number > 0 "
                                 f"(got {value!r})")
        if not 0 < self.gamma <= 1 or not 0 < self.gae_lambda <= 1:
            raise ValueError(f"RllibTrainConfig gamma and gae_lambda must be in (0, 1] (got "
                             f"{self.gamma}, {self.gae_lambda})")
        if self.minibatch > self.train_batch:
            raise ValueError(f"RllibTrainConfig minibatch {self.minibatch} exceeds train_batch "
                             f"{self.train_batch}")
        unknown = set(self.reward) - set(REWARD_TERMS)
        if unknown:
            raise ValueError(f"RllibTrainConfig reward: unknown terms {sorted(unknown)}; the "
                             f"terms are {', '.join(REWARD_TERMS)}")
        RewardWeights(**self.reward)  # validates the values

    @classmethod
    def from_dict(cls, data: dict) -> RllibTrainConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown RLlib training settings {sorted(unknown)}; known: "
                             f"{', '.join(sorted(names))}")
        return cls(**data)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @property
    def robots_learning(self) -> int:
        """Robot-decisions per env step."""
        return 4 if self.mode == "selfplay" else len(LEARNER_AGENTS)

    def env_config(self) -> dict:
        """What every env runner builds its matches from (plain values: it travels)."""
        config = {"mode": self.mode, "vision": self.vision, "match_s": self.match_s,
                  "reward": dict(self.reward)}
        if self.mode == "baseline":
            config.update(opponent=self.opponent, team=self.team)
        return config

    def algorithm_config(self) -> PPOConfig:
        """RLlib's PPO config for this run (new API stack: RLModules, env runners)."""
        return (
            PPOConfig()
            .environment(ENV_NAME, env_config=self.env_config())
            .env_runners(num_env_runners=self.num_env_runners,
                         num_envs_per_env_runner=self.envs_per_runner,
                         num_cpus_per_env_runner=self.cpus_per_runner,
                         rollout_fragment_length="auto")
            .multi_agent(policies={MODULE_ID},
                         policy_mapping_fn=_to_the_shared_policy,
                         policies_to_train=[MODULE_ID])
            .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={
                MODULE_ID: RLModuleSpec(model_config=DefaultModelConfig(
                    fcnet_hiddens=list(self.net_arch), fcnet_activation="tanh",
                    vf_share_layers=False))}))
            .training(train_batch_size_per_learner=self.train_batch,
                      minibatch_size=self.minibatch, num_epochs=self.num_epochs,
                      lr=self.learning_rate, gamma=self.gamma, lambda_=self.gae_lambda,
                      clip_param=self.clip_param, entropy_coeff=self.entropy_coeff,
                      vf_loss_coeff=self.vf_loss_coeff, grad_clip=self.grad_clip)
            .callbacks(TrainingMatches)
            .debugging(seed=self.seed)
        )

    def policy_info(self) -> dict:
        """What goes beside each checkpoint for ``RllibTeam``."""
        return {"module_id": MODULE_ID, "relative_targets": False, "decision_s": 0.1,
                "scaled_observations": True, "vision": self.vision, "framework": "rllib",
                "ray_version": ray.__version__, "trained_with": self.to_dict()}


def _to_the_shared_policy(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    return MODULE_ID


class TrainingMatches(RLlibCallback):
    """Goals and results of the training matches, into RLlib's metrics (``env_runners``)."""

    def on_episode_end(self, *, episode: Any, metrics_logger: Any = None, **kwargs: Any) -> None:
        if metrics_logger is None:
            return
        infos = episode.get_infos(-1)
        agent = LEARNER_AGENTS[0] if LEARNER_AGENTS[0] in infos else next(iter(infos), None)
        if agent is None or "score" not in infos[agent]:
            return
        scored, conceded = infos[agent]["score"]
        metrics_logger.log_value("goals_per_match", scored + conceded, reduce="mean", window=100)
        if agent in LEARNER_AGENTS:  # a learner against a frozen team: its side's results
            metrics_logger.log_value("goals_for", scored, reduce="mean", window=100)
            metrics_logger.log_value("goals_against", conceded, reduce="mean", window=100)
            result = 1.0 if scored > conceded else 0.5 if scored == conceded else 0.0
            metrics_logger.log_value("score_rate", result, reduce="mean", window=100)


@dataclass(frozen=True)
class IterationReport:
    """One PPO iteration, as the progress display and ``progress.jsonl`` show it."""

    iteration: int
    env_steps: int  # sampled so far
    robot_steps: int  # robot-decisions sampled so far (SB3's steps)
    iteration_env_steps: int  # sampled in this iteration
    wall_s: float  # this iteration's wall time, sampling and learning
    episode_return: float | None  # mean over recent episodes, per robot, summed over the match
    goals_for: float | None  # recent training matches, the learner's side (mode baseline)
    goals_against: float | None
    score_rate: float | None
    checkpoint: str | None = None

    @property
    def env_steps_per_s(self) -> float:
        return self.iteration_env_steps / self.wall_s if self.wall_s > 0 else 0.0

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "env_steps_per_s": self.env_steps_per_s}


def _number(value: Any) -> float | None:
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _report(iteration: int, result: dict, wall_s: float, robots: int) -> IterationReport:
    runners = result.get("env_runners", {})
    env_steps = int(_number(runners.get("num_env_steps_sampled_lifetime")) or 0)
    module_steps = runners.get("num_module_steps_sampled_lifetime", {})
    robot_steps = int(_number(module_steps.get(MODULE_ID)) or env_steps * robots)
    per_robot = _number(runners.get("module_episode_returns_mean", {}).get(MODULE_ID))
    return IterationReport(
        iteration, env_steps, robot_steps,
        int(_number(runners.get("num_env_steps_sampled")) or 0), wall_s,
        None if per_robot is None else per_robot / robots,
        _number(runners.get("goals_for")), _number(runners.get("goals_against")),
        _number(runners.get("score_rate")))


def connect(address: str | None = None, num_cpus: int | None = None) -> dict:
    """Start a local Ray instance (``address=None``; ``num_cpus`` logical CPUs, default this
    machine's) or join the cluster at ``address``; returns the cluster's resources."""
    if ray.is_initialized():
        return ray.cluster_resources()
    kwargs: dict[str, Any] = {"include_dashboard": False, "logging_level": logging.WARNING}
    if address is None:
        kwargs["num_cpus"] = num_cpus
    elif num_cpus is not None:
        raise ValueError("num_cpus is for a local Ray instance; a cluster has the CPUs its "
                         "nodes were started with")
    ray.init(address=address, **kwargs)
    return ray.cluster_resources()


def check_cpus(config: RllibTrainConfig, resources: dict) -> float:
    """The cluster's CPUs, if the env runners fit in them (else :class:`ClusterTooSmall`)."""
    needed = config.num_env_runners * config.cpus_per_runner
    have = float(resources.get("CPU", 0.0))
    if needed > have:
        raise ClusterTooSmall(f"{config.num_env_runners} env runners × {config.cpus_per_runner} "
                              f"CPUs need {needed} CPUs; the Ray cluster has {have:g}")
    return have


def train(config: RllibTrainConfig, out: str | Path, *, address: str | None = None,
          num_cpus: int | None = None,
          on_iteration: Callable[[IterationReport], None] | None = None,
          shutdown: bool = True) -> dict:
    """Run ``config`` (module docstring); outputs under ``out``. ``on_iteration`` gets each
    :class:`IterationReport` as it ends. Ray is shut down at the end unless ``shutdown`` is
    False (then a Ray this call found running is left as it was either way)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    was_running = ray.is_initialized()
    resources = connect(address, num_cpus)
    try:
        have = check_cpus(config, resources)
        (out / "config.json").write_text(json.dumps(
            {**config.to_dict(), "address": address, "cluster_cpus": have}, indent=2) + "\n")
        register_env(ENV_NAME, make_rllib_env)
        algo = config.algorithm_config().build_algo()
        reports: list[IterationReport] = []
        started = time.perf_counter()
        try:
            with (out / "progress.jsonl").open("w") as log:
                for iteration in itertools.count(1):
                    t0 = time.perf_counter()
                    result = algo.train()
                    report = _report(iteration, result, time.perf_counter() - t0,
                                     config.robots_learning)
                    done = (iteration == config.iterations or (
                        config.total_steps is not None
                        and report.robot_steps >= config.total_steps))  # either limit
                    if config.checkpoint_every and iteration % config.checkpoint_every == 0:
                        path = save_checkpoint(algo, out / "checkpoints" / f"iter_{iteration:05d}",
                                               config, report)
                        report = dataclasses.replace(report, checkpoint=str(path))
                    log.write(json.dumps(report.to_dict()) + "\n")
                    log.flush()
                    reports.append(report)
                    if on_iteration is not None:
                        on_iteration(report)
                    if done:
                        break
            final = save_checkpoint(algo, out / FINAL_DIR, config, reports[-1])
        finally:
            algo.stop()
        wall = time.perf_counter() - started
        last = reports[-1]
        summary = {"iterations": len(reports), "env_steps": last.env_steps,
                   "robot_steps": last.robot_steps, "wall_s": wall,
                   "env_steps_per_s": last.env_steps / wall if wall > 0 else 0.0,
                   "final": str(final), "cluster_cpus": have, "address": address,
                   "last_iteration": last.to_dict()}
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        return summary
    finally:
        if shutdown and not was_running:
            ray.shutdown()


def save_checkpoint(algo: Any, path: Path, config: RllibTrainConfig,
                    report: IterationReport) -> Path:
    """An algorithm checkpoint at ``path`` with its ``ubot_policy.json``."""
    path = Path(algo.save_to_path(str(Path(path).resolve())))
    write_policy_info(path, **config.policy_info(), iteration=report.iteration,
                      env_steps=report.env_steps, robot_steps=report.robot_steps)
    return path



def measure_sampling(config: RllibTrainConfig, env_steps: int = 2000, rounds: int = 3, *,
                     address: str | None = None, num_cpus: int | None = None) -> dict:
    """Sampling alone, no learning: ``rounds`` times, all env runners together collect
    ``env_steps`` env steps (the train batch, split among the runners as in training) with
    the untrained policy (RLlib's ``synchronous_parallel_sample``, as a PPO iteration
    does). A first round, not counted, warms the runners up. Returns the rates per round
    and their median, in env steps and in robot-decisions per second."""
    from ray.rllib.execution.rollout_ops import synchronous_parallel_sample

    config = dataclasses.replace(config, train_batch=env_steps,
                                 minibatch=min(config.minibatch, env_steps))
    was_running = ray.is_initialized()
    resources = connect(address, num_cpus)
    try:
        check_cpus(config, resources)
        register_env(ENV_NAME, make_rllib_env)
        algo = config.algorithm_config().build_algo()
        try:
            rates = []
            for round_ in range(rounds + 1):
                t0 = time.perf_counter()
                episodes = synchronous_parallel_sample(
                    worker_set=algo.env_runner_group, max_env_steps=env_steps,
                    _uses_new_env_runners=True)
                wall = time.perf_counter() - t0
                sampled = sum(e.env_steps() for e in episodes)
                if round_:
                    rates.append(sampled / wall)
        finally:
            algo.stop()
    finally:
        if not was_running:
            ray.shutdown()
    median = float(sorted(rates)[len(rates) // 2])
    return {"num_env_runners": config.num_env_runners,
            "envs_per_runner": config.envs_per_runner, "env_steps_per_round": env_steps,
            "env_steps_per_s": rates, "median_env_steps_per_s": median,
            "median_robot_decisions_per_s": median * config.robots_learning}
