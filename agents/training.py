"""Training a team strategy with stable-baselines3: the config, the callbacks, the run.

``ubot_cli/train_strategy.py`` is the command line over :func:`train`. One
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
  periodic evaluation against the baseline (``agents.evaluation_matches``), which
  also keeps the best policy so far;
* **stages**: at given steps the run changes its learning rate, sets its exploration noise
  anew, starts a fresh optimizer, warms its critic up again, or evaluates differently
  (``agents.callbacks.Stages``), so a recipe of several phases is one command and resumes
  as one run;
* checkpoints every ``checkpoint_every`` steps and when stopped (Ctrl-C, SIGTERM), each a
  policy file written whole; a run resumes from its own folder and config
  (:func:`resume_point`, :func:`resumed_config`), and a new run never writes into another's
  folder (:func:`new_run_problem`).

A "step" here is one robot-decision (what SB3 counts): each env step of a
match gives two, one per learning robot.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import shutil
import sys
import time
import tomllib
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.learned import POLICY_INFO_KEY, read_policy_info, save_policy
from agents.registry import SELF_PLAY, TEAM_NAMES
from agents.residual import PRIORS, RESIDUAL_SCALE
from controllers.param_checks import (
    ParameterError,
    require,
    require_finite,
    require_int,
    require_non_negative,
    require_positive,
    require_range,
)
from teamserver.observation import ACTION_SIZE
from ubot_env.files import write_atomically
from ubot_env.rewards import REWARD_TERMS, RewardWeights
from ubot_env.vision import VISION_PROFILES

# stable-baselines3 and torch are imported where a run needs them, so a config (and a
# command line) is checked in a fraction of a second.
ALGORITHMS = ("PPO", "A2C", "SAC", "TD3")
ON_POLICY = ("PPO", "A2C")
# What the model was built with: a resumed run cannot change these.
FIXED_BY_THE_MODEL = ("algorithm", "net_arch", "log_std_init", "prior", "residual_scale",
                      "start_from", "imitation_matches", "imitation_teacher", "imitation_epochs",
                      "imitation_rounds", "imitation_round_matches", "imitation_beta", "features",
                      "activation")
FEATURES = ("plain", "ego")  # what the layers see: the scaled observation, or it + EgoFeatures
ACTIVATIONS = ("tanh", "relu")
ENV_OPTIONS = ("command_rate", "dribbler_level", "warmup_ticks", "robots")
# What a stage may change (TrainConfig.stages): the settings it sets from then on, and
# what it does once (log_std_init: the exploration noise set anew; critic_warmup_rollouts:
# the actor frozen again for that many rollouts; reset_optimizer: Adam's moments dropped).
STAGE_SETTINGS = ("learning_rate", "eval_every", "eval_matches")
STAGE_ONCE = ("log_std_init", "critic_warmup_rollouts", "reset_optimizer")


def team_problem(spec: object) -> str | None:
    """Why ``spec`` cannot name a team for ``make_team`` (without loading it), or None."""
    if not isinstance(spec, str) or not spec:
        return "must name a team (a string)"
    if spec in TEAM_NAMES:
        return None
    if spec.endswith(".zip") or "/" in spec or os.sep in spec:
        if os.path.isfile(spec) or os.path.isfile(os.path.join(spec, "rllib_checkpoint.json")):
            return None
        return "is no policy file (no such file)"
    return f"is no team: one of {', '.join(TEAM_NAMES)} or a policy file"


@dataclass
class TrainConfig:
    """Everything one training run needs (see the module docstring); TOML keys are the
    field names. Every field is checked at construction: a bad value raises a
    :class:`~controllers.param_checks.ParameterError` naming it."""

    algorithm: str = "PPO"
    total_steps: int = 2_000_000  # robot-decisions
    n_envs: int = 4  # matches played at once (one process each)
    seed: int = 0
    vision: str = "ssl"
    match_s: float = 120.0  # match length in training, s
    # the env as the policy meets it (UbotSoccer2v2's settings): the policy file records
    # them, and every match it later plays is set up the same way
    relative_targets: bool = False  # targets as offsets from the robot's pose (else absolute)
    relative_reach: float = 1.0  # m; the largest offset a relative target can ask for
    decision_ticks: int = 5  # 20 ms firmware ticks per decision (5: every 100 ms)
    goal_ends_episode: bool = False  # a goal ends the training episode (else: kick-off)
    # the env's other settings, as UbotSoccer2v2 takes them (ENV_OPTIONS): command_rate
    # (team-server commands per s), dribbler_level (1..9), warmup_ticks, robots (a robot
    # file from ubot_cli.calibrate, or four: every match is played by those robots). For
    # training and its imitation matches; the evaluations play the env as it ships.
    env_options: dict = field(default_factory=dict)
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
    # or a policy file (same network): its weights, actor and critic, with the exploration
    # noise set anew from log_std_init (fine-tuning, or RL resumed from a saved clone)
    start_from: str | None = None
    # or a clone: before RL, fit the actor to the baseline's decisions in this many matches
    imitation_matches: int = 0
    imitation_epochs: int = 20
    # whom the clone imitates: the baseline, or any team make_team makes ("residual", the
    # shipped residual; "trained", the shipped pure team; a policy file)
    imitation_teacher: str = "baseline"
    # then DAgger: rounds that play the clone (the baseline driving a share imitation_beta of
    # the decisions, halved each round) while a shadow baseline labels what it met, and refit
    imitation_rounds: int = 0
    imitation_round_matches: int = 20
    imitation_beta: float = 0.5
    # stages: [{at = step, learning_rate = ..., log_std_init = ..., ...}, ...] in step
    # order (STAGE_SETTINGS, STAGE_ONCE; in TOML, [[train.stages]] tables); on-policy only
    stages: list = field(default_factory=list)
    # reward weights, RewardWeights' field names
    reward: dict = field(default_factory=dict)
    # the network and the algorithm
    net_arch: list = field(default_factory=lambda: [256, 256])
    # "ego": robot-centred features (agents.ego_features) computed in front of the layers
    features: str = "plain"
    activation: str = "tanh"
    # the exploration noise's log σ at the start: one number, or one per action dimension
    # (teamserver.observation.ACTION_FIELDS: x, y, θ, kick, kick force, dribbler)
    log_std_init: float | list = -1.0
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
    # whom the evaluations play (best.zip is chosen on them): None for the training opponent
    # (the last of a curriculum; the baseline in self-play)
    eval_opponent: str | None = None
    eval_matches: int = 20
    eval_workers: int = 2
    checkpoint_every: int = 500_000
    # each match process runs the policy itself for a whole rollout (agents.worker_rollouts)
    # instead of the learner stepping all matches decision by decision: faster on few cores
    rollout_workers: bool = False
    # the processes the matches run in (0: one per match); several matches to a process
    # take turns in it, and with rollout_workers share one forward pass a step
    match_processes: int = 0
    torch_threads: int = 1  # while the match workers collect: they have the cores
    update_threads: int = 2  # while they wait for the gradient steps (2 cores here)
    # the linear layers' matrix products (agents.linear_backend): "auto" (oneDNN where this
    # torch has it: 2.3x MKL's products on this AMD CPU), "onednn", "torch" (torch's BLAS)
    linear_backend: str = "auto"

    def __post_init__(self) -> None:
        require(self, "algorithm", self.algorithm in ALGORITHMS,
                f"must be one of {', '.join(ALGORITHMS)}")
        for name in ("total_steps", "n_envs", "n_steps", "batch_size", "n_epochs",
                     "eval_matches", "eval_workers", "league_size", "torch_threads",
                     "update_threads"):
            require_int(self, name, 1)
        for name in ("seed", "eval_every", "checkpoint_every", "league_every",
                     "critic_warmup_rollouts", "imitation_matches", "imitation_epochs",
                     "imitation_rounds"):
            require_int(self, name, 0)
        require_int(self, "imitation_round_matches", 1)
        problem = team_problem(self.imitation_teacher)
        require(self, "imitation_teacher", problem is None, str(problem))
        require_range(self, "imitation_beta", 0.0, 1.0)
        require(self, "imitation_rounds", not self.imitation_rounds or self.imitation_matches,
                "needs imitation_matches > 0 (DAgger refines a clone)")
        require(self, "features", self.features in FEATURES,
                f"must be one of {', '.join(FEATURES)}")
        require(self, "activation", self.activation in ACTIVATIONS,
                f"must be one of {', '.join(ACTIVATIONS)}")
        require(self, "vision", isinstance(self.vision, str) and self.vision in VISION_PROFILES,
                f"must be one of {', '.join(sorted(VISION_PROFILES))}")
        require_positive(self, "match_s", "learning_rate", "clip_range", "max_grad_norm",
                         "relative_reach")
        require(self, "rollout_workers", not self.rollout_workers or
                self.algorithm in ON_POLICY, "needs an on-policy algorithm (PPO, A2C)")
        for name in ("relative_targets", "goal_ends_episode", "rollout_workers"):
            require(self, name, isinstance(getattr(self, name), bool), "must be true or false")
        require_int(self, "decision_ticks", 1)
        require(self, "match_processes", isinstance(self.match_processes, int) and not
                isinstance(self.match_processes, bool) and self.match_processes >= 0 and (
                    self.match_processes == 0 or self.n_envs % self.match_processes == 0),
                f"must be 0 (one process per match) or divide n_envs ({self.n_envs})")
        self._check_env_options()
        self._check_linear_backend()
        require_non_negative(self, "ent_coef", "vf_coef")
        if isinstance(self.log_std_init, list | tuple):
            require(self, "log_std_init", len(self.log_std_init) == ACTION_SIZE and all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in self.log_std_init),
                f"must be a finite number or {ACTION_SIZE} of them, one per action dimension")
        else:
            require_finite(self, "log_std_init")
        if self.start_from is not None:
            require(self, "start_from", isinstance(self.start_from, str)
                    and os.path.isfile(self.start_from), "must be a policy file (no such file)")
            require(self, "start_from", not self.imitation_matches and self.prior is None
                    and self.algorithm in ON_POLICY,
                    "needs an on-policy algorithm, no prior and no imitation_matches (the "
                    "policy file is where it starts)")
        for name in ("gamma", "gae_lambda"):
            require_range(self, name, 0.0, 1.0)
            require(self, name, getattr(self, name) > 0, "must lie in (0, 1]")
        require_range(self, "league_share", 0.0, 1.0)
        if self.target_kl is not None:
            require_positive(self, "target_kl")
        from ubot_env.referee import MatchRules

        MatchRules(duration_s=self.match_s)  # a match length the rules take
        if self.eval_opponent is not None:
            problem = team_problem(self.eval_opponent)
            require(self, "eval_opponent", problem is None, f"{problem} (or None: the "
                    "training opponent)")
        problem = team_problem(self.opponent) if self.opponent != SELF_PLAY else None
        require(self, "opponent", problem is None, f"{problem} (or {SELF_PLAY!r}: self-play)")
        require(self, "prior", self.prior is None or self.prior in PRIORS,
                f"must be None or one of {', '.join(PRIORS)}")
        require(self, "residual_scale", _numbers(self.residual_scale, len(RESIDUAL_SCALE)),
                f"must be {len(RESIDUAL_SCALE)} finite numbers >= 0")
        require(self, "net_arch", isinstance(self.net_arch, list | tuple) and bool(self.net_arch)
                and all(isinstance(n, int) and not isinstance(n, bool) and n >= 1
                        for n in self.net_arch),
                "must be a list of layer widths, integers >= 1")
        require(self, "reward", isinstance(self.reward, dict), "must be a table of weights")
        unknown = set(self.reward) - set(REWARD_TERMS)
        require(self, "reward", not unknown, f"has unknown terms {sorted(unknown)}; the terms "
                f"are {', '.join(REWARD_TERMS)}")
        try:
            RewardWeights(**self.reward)
        except ParameterError as error:  # names RewardWeights.<term>
            raise ParameterError(f"TrainConfig.reward: {error}") from None
        require(self, "curriculum", isinstance(self.curriculum, list | tuple),
                "must be a list of [until_step, team]")
        for entry in self.curriculum:
            shape = (isinstance(entry, list | tuple) and len(entry) == 2
                     and isinstance(entry[0], int) and not isinstance(entry[0], bool)
                     and entry[0] >= 0)
            require(self, "curriculum", shape, f"entries are [until_step, team] (got {entry!r})")
            problem = team_problem(entry[1])
            require(self, "curriculum", problem is None, f"team {entry[1]!r} {problem}")
        require(self, "imitation_matches", not self.imitation_matches or (
            self.prior is None and self.algorithm in ON_POLICY),
            "needs an on-policy algorithm and no prior (a residual already starts as the "
            "baseline)")
        require(self, "opponent", self.opponent != SELF_PLAY or not (
            self.curriculum or self.league_every),
            "'self' plays itself: it takes no curriculum and no league")
        self._check_stages()
        robots = self.n_envs * self.robots_per_match
        require(self, "batch_size", self.algorithm not in ON_POLICY
                or self.batch_size <= self.n_steps * robots,
                f"exceeds a rollout ({self.n_steps} steps × {robots} robots)")

    def _check_linear_backend(self) -> None:
        from agents.linear_backend import BACKENDS, onednn_available

        require(self, "linear_backend", self.linear_backend in BACKENDS,
                f"must be one of {', '.join(BACKENDS)}")
        require(self, "linear_backend", self.linear_backend != "onednn"
                or onednn_available(), "is 'onednn', but this torch has no oneDNN linear "
                "product on this CPU: use 'auto' or 'torch'")

    def _check_stages(self) -> None:
        require(self, "stages", isinstance(self.stages, list | tuple),
                "must be a list of tables {at = step, setting = value, ...}")
        require(self, "stages", not self.stages or self.algorithm in ON_POLICY,
                "needs an on-policy algorithm (PPO, A2C)")
        last = 0
        for k, stage in enumerate(self.stages):
            name = f"TrainConfig.stages[{k}]"  # the errors name the stage and its setting

            def check(ok: bool, what: str, why: str, name: str = name) -> None:
                if not ok:
                    raise ParameterError(f"{name}{what} {why}")

            check(isinstance(stage, dict), "", f"must be a table (got {stage!r})")
            at = stage.get("at")
            check(isinstance(at, int) and not isinstance(at, bool)
                  and last < at < self.total_steps, ".at", f"must be a step after the previous "
                  f"stage's and before total_steps ({self.total_steps}) (got {at!r})")
            last = at
            unknown = sorted(set(stage) - {"at", *STAGE_SETTINGS, *STAGE_ONCE})
            check(not unknown, "", f"has unknown settings {unknown}; a stage sets "
                  f"{', '.join(STAGE_SETTINGS + STAGE_ONCE)}")
            check(isinstance(stage.get("reset_optimizer", False), bool), ".reset_optimizer",
                  f"must be true or false (got {stage.get('reset_optimizer')!r})")
            values = {k: v for k, v in stage.items() if k not in ("at", "reset_optimizer")}
            try:  # each value under the field's own rules
                dataclasses.replace(self, stages=[], **values)
            except ParameterError as error:  # "TrainConfig.<field> ..." -> the stage's
                raise ParameterError(str(error).replace("TrainConfig", name, 1)) from None

    def in_stage(self, done: int) -> TrainConfig:
        """The config as it stands once the first ``done`` stages have begun: their
        settings (STAGE_SETTINGS) on top of the run's."""
        changes: dict = {}
        for stage in self.stages[:done]:
            changes.update({k: v for k, v in stage.items() if k in STAGE_SETTINGS})
        return dataclasses.replace(self, **changes) if changes else self

    def stages_due(self, step: int) -> int:
        """How many stages are due by ``step`` (each begins at the first rollout that
        starts at or after its ``at``; a checkpoint records how many had begun)."""
        return sum(stage["at"] <= step for stage in self.stages)

    @property
    def robots_per_match(self) -> int:
        """Learning robots per match: 4 in self-play, else 2."""
        return 4 if self.opponent == SELF_PLAY else 2

    @classmethod
    def from_file(cls, path: str | Path, **overrides: Any) -> TrainConfig:
        """A TOML file (``[train]`` table or top level), then ``overrides`` on top."""
        try:
            data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as error:
            raise ParameterError(f"{path} is not valid TOML: {error}") from None
        data = data.get("train", data)
        return cls.from_dict({**data, **overrides})

    @classmethod
    def from_dict(cls, data: dict) -> TrainConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ParameterError(f"unknown training settings {sorted(unknown)}; known: "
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

    @property
    def eval_team(self) -> str:
        """Whom the evaluations play: ``eval_opponent``, else the training opponent."""
        if self.eval_opponent is not None:
            return self.eval_opponent
        return "baseline" if self.opponent == SELF_PLAY else self.opponent

    @property
    def decision_s(self) -> float:
        from ubot_env.params import WorldParams

        return self.decision_ticks * WorldParams().timing.tick_ms / 1000.0

    def _check_env_options(self) -> None:
        options = self.env_options
        require(self, "env_options", isinstance(options, dict), "must be a table of settings")
        unknown = sorted(set(options) - set(ENV_OPTIONS))
        require(self, "env_options", not unknown, f"has unknown settings {unknown}; the "
                f"settings are {', '.join(ENV_OPTIONS)} (the others are fields of their own)")

        def integer(name: str, low: int, high: float = math.inf) -> None:
            value = options[name]
            require(self, "env_options", isinstance(value, int) and not isinstance(value, bool)
                    and low <= value <= high, f"{name} must be an integer in [{low}, {high}] "
                    f"(got {value!r})")

        for name, low, high in (("command_rate", 1, math.inf), ("dribbler_level", 1, 9),
                                ("warmup_ticks", 0, math.inf)):
            if name in options:
                integer(name, low, high)
        if "robots" in options:
            robots = options["robots"]
            files = [robots] if isinstance(robots, str) else robots
            require(self, "env_options", isinstance(files, list | tuple) and len(files) in (1, 4)
                    and all(isinstance(f, str) and os.path.isfile(f) for f in files),
                    f"robots must be a robot file or a list of four (got {robots!r}: not "
                    f"every one is a file)")

    def env_kwargs(self) -> dict:
        from ubot_env.referee import MatchRules

        options = dict(self.env_options)
        if isinstance(options.get("robots"), list | tuple) and len(options["robots"]) == 1:
            options["robots"] = options["robots"][0]
        return {**options, "vision": self.vision,
                "rules": MatchRules(duration_s=self.match_s,
                                    goal_ends_episode=self.goal_ends_episode),
                "reward_weights": RewardWeights(**self.reward), "prior": self.prior,
                "residual_scale": tuple(self.residual_scale),
                "relative_targets": self.relative_targets,
                "relative_reach": self.relative_reach, "decision_ticks": self.decision_ticks}

    def policy_info(self) -> dict:
        """What goes into the policy file for ``LearnedTeam``: how its matches must read its
        actions and how often it decides, and the rest of how it was trained."""
        return {"relative_targets": self.relative_targets,
                "relative_reach": self.relative_reach, "decision_s": self.decision_s,
                "prior": self.prior, "residual_scale": list(self.residual_scale),
                "vision": self.vision, "trained_with": self.to_dict()}


def _numbers(values: object, count: int) -> bool:
    return (isinstance(values, list | tuple) and len(values) == count
            and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                    and v >= 0 for v in values))


# --- the run folder ------------------------------------------------------------------------
# What a run writes into its folder; --overwrite removes these (and nothing else).
RUN_OUTPUTS = ("config.json", "run.json", "summary.json", "evaluations.json",
               "imitation.json", "imitation", "latest.zip", "best.zip", "final.zip", "checkpoints",
               "league", "tb")
CHECKPOINT = re.compile(r"model_(\d+)_steps\.zip")


def is_run_folder(path: Path) -> bool:
    """Whether ``path`` is a training run's folder: its config.json (and, since issue 19,
    run.json) says so."""
    return (Path(path) / "config.json").is_file()


def new_run_problem(out: Path, overwrite: bool = False) -> str | None:
    """Why a new run cannot start in ``out`` (nothing is created): it is not a folder one
    can write, or it holds something already (another run, unless ``overwrite``)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        return f"{out} exists and is not a folder"
    if out.is_dir() and any(out.iterdir()):
        if not is_run_folder(out):
            return f"{out} is not empty and holds no training run: choose a new folder"
        if not overwrite:
            resume = f"resume it (--resume {out}), " if checkpoints_of(out) else ""
            return (f"{out} holds another training run: {resume}choose a new folder, or "
                    f"replace it (--overwrite)")
    return None


@dataclass(frozen=True)
class ResumePoint:
    """Where a resumed run goes on from: the checkpoint, its step, its run's config."""

    checkpoint: Path
    step: int
    config: dict  # the run's own config (config.json, or the policy file's trained_with)
    folder: Path | None  # the run folder it belongs to (None: a bare policy file)


def checkpoints_of(folder: Path) -> list[tuple[int, Path]]:
    """A run folder's checkpoints, (step, path), oldest first; final.zip counts at the
    step summary.json gives it."""
    found = [(int(m.group(1)), p) for p in (Path(folder) / "checkpoints").glob("model_*.zip")
             if (m := CHECKPOINT.fullmatch(p.name))]
    summary, final = Path(folder) / "summary.json", Path(folder) / "final.zip"
    if summary.is_file() and final.is_file():
        try:
            found.append((int(json.loads(summary.read_text())["steps"]), final))
        except (ValueError, KeyError, TypeError):
            pass  # a summary one cannot read: the checkpoints still count
    return sorted(found)


def resume_point(path: str | Path) -> ResumePoint:
    """What ``--resume path`` goes on from: a run folder (its newest checkpoint), a
    checkpoint or policy file of a run folder, or a policy file that carries the config it
    was trained with. ParameterError, naming the path, for anything else; nothing written."""
    path = Path(path)
    folder: Path | None = None
    if path.is_dir():
        if not is_run_folder(path):
            raise ParameterError(f"{path} is no training run folder (no config.json)")
        folder, found = path, checkpoints_of(path)
        if not found:
            raise ParameterError(f"{path} has no checkpoint yet: nothing to resume (start it "
                                 f"again with --out {path} --overwrite)")
        step, checkpoint = found[-1]
    elif path.is_file() and path.suffix == ".zip":
        checkpoint = path
        for candidate in (path.parent.parent if path.parent.name == "checkpoints" else None,
                          path.parent):
            if candidate is not None and is_run_folder(candidate):
                folder = candidate
                break
        match = CHECKPOINT.fullmatch(path.name)
        step = int(match.group(1)) if match else -1
    else:
        raise ParameterError(f"{path}: no run folder or checkpoint (.zip) there")
    if folder is not None:
        try:
            config = json.loads((folder / "config.json").read_text())
        except ValueError as error:
            raise ParameterError(f"{folder / 'config.json'} is not JSON: {error}") from None
    else:
        try:
            config = read_policy_info(checkpoint).get("trained_with")
        except Exception as error:  # a zip that is no SB3 file: say so, in one line
            raise ParameterError(f"{path} is no policy file ({error})") from None
        if not isinstance(config, dict):
            raise ParameterError(f"{path} does not say how it was trained: resume a run "
                                 f"folder instead")
    if step < 0:
        try:
            step = int(read_policy_info(checkpoint).get("steps", 0))
        except Exception as error:
            raise ParameterError(f"{path} is no policy file ({error})") from None
    return ResumePoint(checkpoint, step, config, folder)


def resumed_config(point: ResumePoint, changes: dict) -> TrainConfig:
    """The run's own config with ``changes`` (what the user gave explicitly) on top;
    ParameterError for a change the model cannot take."""
    fixed = sorted(k for k in changes if k in FIXED_BY_THE_MODEL
                   and changes[k] != point.config.get(k))
    if fixed:
        raise ParameterError(f"a resumed run keeps what its model was built with: cannot "
                             f"change {', '.join(fixed)}")
    return TrainConfig.from_dict({**point.config, **changes})


def _write_json(path: Path, data: object) -> None:
    write_atomically(path, json.dumps(data, indent=1) + "\n")


def save_policy_atomically(model: Any, path: Path, **info: Any) -> Path:
    """``save_policy`` to a temporary file beside ``path``, then a rename: a policy file is
    whole or absent, whenever the run is stopped."""
    path = Path(path)
    temporary = path.with_name(f".{path.stem}.{os.getpid()}.tmp.zip")
    try:
        save_policy(model, temporary, **info)
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()
    return path


# --- callbacks -----------------------------------------------------------------------------
def __getattr__(name: str) -> Any:  # UpdateThreads needs SB3: imported on first use
    if name == "UpdateThreads":
        from agents.callbacks import UpdateThreads

        return UpdateThreads
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_callbacks(config: TrainConfig, out: Path, start_step: int = 0,
                   stages_done: int = 0) -> list:
    """The run's SB3 callbacks (agents.callbacks: reward terms, torch threads, opponents,
    warm-up, stages, evaluation, checkpoints), given what each needs from ``config``.
    ``stages_done``: how many of its stages a resumed run had begun."""
    from agents import callbacks as cb

    def save(model: Any, path: Path) -> Path:
        return save_policy_atomically(model, path, **config.policy_info(),
                                      stages_done=stages_done_of(model))

    callbacks: list = [cb.RewardTerms(), cb.UpdateThreads(config.torch_threads,
                                                          config.update_threads)]
    if config.opponent != SELF_PLAY:  # in self-play the other team is the learner itself
        callbacks.append(cb.Opponents(
            config.opponent_at, n_envs=config.n_envs, robots_per_match=config.robots_per_match,
            league_dir=out / "league", league_every=config.league_every,
            league_share=config.league_share, league_size=config.league_size,
            seed=config.seed + 7, start_step=start_step, save=save))
    evaluation = cb.Evaluation(
        lambda path, settings=config: evaluate_policy(path, settings), every=config.eval_every,
        out=out, start_step=start_step, save=save, write_json=_write_json,
        opponent=config.eval_team) if config.eval_every or any(
            s.get("eval_every") for s in config.stages) else None
    warmup = cb.CriticWarmup(config.critic_warmup_rollouts if start_step == 0 else 0)
    if config.stages:  # before the warm-up, which counts the rollouts a stage restarts
        callbacks.append(cb.Stages(config.stages, done=stages_done, settings=config.in_stage,
                                   warmup=warmup, evaluation=evaluation))
    if warmup.left or config.stages:
        callbacks.append(warmup)
    if evaluation is not None:
        callbacks.append(evaluation)
    if config.checkpoint_every:
        callbacks.append(cb.Checkpoints(lambda model: save_checkpoint(model, config, out),
                                        every=config.checkpoint_every, start_step=start_step))
    return callbacks


def save_checkpoint(model: Any, config: TrainConfig, out: Path) -> Path:
    """``out/checkpoints/model_<step>_steps.zip`` now, atomically."""
    step = int(model.num_timesteps)
    return save_policy_atomically(model, Path(out) / "checkpoints" / f"model_{step}_steps.zip",
                                  **config.policy_info(), steps=step,
                                  stages_done=stages_done_of(model))


def stages_done_of(model: Any) -> int:
    """How many of its run's stages ``model`` had begun (``agents.callbacks.Stages`` keeps
    the count on it); what a resumed run reads back from the policy file."""
    return int(getattr(model, "stages_done", 0))


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def clone_baseline(model: Any, config: TrainConfig, out: Path) -> dict:
    """Behaviour cloning before RL: the actor fitted to the baseline's decisions in
    ``imitation_matches`` matches, then ``imitation_rounds`` DAgger rounds (each plays the
    clone so far, saved as ``imitation/round_<k>.zip``, with the baseline labelling the
    states it reached, and refits on everything). With evaluations on, each round's clone
    is evaluated first; ``imitation.json`` has the losses and scores round by round."""
    from agents.imitation import Demonstrations, clone_into, collect_demonstrations

    options = {k: v for k, v in config.env_kwargs().items() if k in ENV_OPTIONS}
    env_kwargs = {**options, "vision": config.vision,
                  "relative_targets": config.relative_targets,
                  "relative_reach": config.relative_reach,
                  "decision_ticks": config.decision_ticks}

    def fit(demos: Demonstrations, label: str) -> dict:
        start = time.perf_counter()

        def progress(epoch: int, epochs: int, train: float, val: float) -> None:
            if epoch == epochs or epoch % 5 == 0:
                _say(f"imitation {label}: epoch {epoch}/{epochs}, mse {train:.5f} "
                     f"(held out {val:.5f}), {time.perf_counter() - start:.0f} s")

        return clone_into(model.policy, demos, epochs=config.imitation_epochs,
                          seed=config.seed, progress=progress)

    def collect(matches: int, seed: int, **kwargs: Any) -> Demonstrations:
        start = time.perf_counter()
        demos = collect_demonstrations(matches, seed=seed, duration_s=config.match_s,
                                       workers=config.eval_workers,
                                       teacher=config.imitation_teacher, **kwargs,
                                       **env_kwargs)
        _say(f"imitation: {len(demos):,} samples from {matches} matches in "
             f"{time.perf_counter() - start:.0f} s")
        return demos

    demos = collect(config.imitation_matches, config.seed + 100_000)
    report: dict = {"samples": len(demos), **fit(demos, "round 0"), "rounds": []}
    _write_json(out / "imitation.json", report)
    for k in range(config.imitation_rounds):
        path = save_policy_atomically(model, _ensure_dir(out / "imitation") / f"round_{k}.zip",
                                      **config.policy_info())
        entry: dict = {"round": k, "policy": str(path)}
        if config.eval_every:
            entry["evaluation"] = summary_row(evaluate_policy(path, config))
            _say(f"imitation round {k} against {config.eval_team}: {entry['evaluation']}")
        beta = config.imitation_beta * 0.5 ** k
        more = collect(config.imitation_round_matches, config.seed + 200_000 + 1000 * k,
                       learner=str(path), beta=beta)
        demos = Demonstrations.concatenate([demos, more])
        entry.update(beta=beta, samples=len(demos), **fit(demos, f"round {k + 1}"))
        report["rounds"].append(entry)
        report["samples"] = len(demos)
        _write_json(out / "imitation.json", report)
    # the clone RL starts from, saved and (with evaluations on) evaluated: a learning curve's
    # first point
    path = save_policy_atomically(model, _ensure_dir(out / "imitation") / "final.zip",
                                  **config.policy_info())
    report["final"] = {"policy": str(path)}
    if config.eval_every:
        report["final"]["evaluation"] = summary_row(evaluate_policy(path, config))
        _say(f"imitation, the clone RL starts from, against {config.eval_team}: "
             f"{report['final']['evaluation']}")
    _write_json(out / "imitation.json", report)
    return report


def summary_row(summary: Any) -> dict:
    """An ``EvaluationSummary`` as the JSON row the run's files hold."""
    overall = summary.overall
    return {"score_rate": overall.score_rate, "win_rate": overall.win_rate,
            "goals_for": overall.goals_for_per_match,
            "goals_against": overall.goals_against_per_match,
            "score_interval": list(summary.score_interval)}


def _ensure_dir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


def evaluate_policy(path: str | Path, config: TrainConfig):
    """``config.eval_matches`` matches of the policy at ``path`` against ``config.eval_team``
    (the training opponent unless ``eval_opponent`` says otherwise)."""
    from agents.evaluation_matches import EvaluationConfig, evaluate

    run = evaluate(EvaluationConfig(policy=str(path), opponent=config.eval_team,
                                    matches=config.eval_matches, seed=10_000,
                                    vision=config.vision, duration_s=config.match_s),
                   workers=config.eval_workers)
    return run.summary


# --- the run -------------------------------------------------------------------------------
def algorithm_kwargs(config: TrainConfig) -> dict:
    """The algorithm's settings from ``config`` (what a resumed model takes again too)."""
    kwargs: dict = {"learning_rate": config.learning_rate, "gamma": config.gamma}
    if config.algorithm in ON_POLICY:
        kwargs.update(n_steps=config.n_steps, gae_lambda=config.gae_lambda,
                      ent_coef=config.ent_coef, vf_coef=config.vf_coef,
                      max_grad_norm=config.max_grad_norm)
        if config.algorithm == "PPO":
            kwargs.update(batch_size=config.batch_size, n_epochs=config.n_epochs,
                          clip_range=config.clip_range, target_kl=config.target_kl)
    else:
        kwargs["batch_size"] = config.batch_size
    return kwargs


def policy_kwargs_of(config: TrainConfig) -> dict:
    """The SB3 policy's settings: its layers, activation, features extractor, start noise."""
    import torch

    kwargs: dict = {"activation_fn": {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[
        config.activation]}
    if config.algorithm in ON_POLICY:
        kwargs.update(net_arch={"pi": list(config.net_arch), "vf": list(config.net_arch)},
                      log_std_init=float(np.mean(config.log_std_init)))
    else:
        kwargs["net_arch"] = list(config.net_arch)
    if config.features == "ego":
        from agents.ego_features import EgoFeatures
        from agents.residual import ObservationScaler
        from ubot_env.params import FieldParams

        field = FieldParams()
        kwargs.update(features_extractor_class=EgoFeatures, features_extractor_kwargs={
            "scale": [float(v) for v in ObservationScaler(field).scale],
            "half_length": field.half_length})
    return kwargs


def build_model(config: TrainConfig, env: Any, tensorboard: str | None):
    import stable_baselines3 as sb3
    import torch

    from agents.linear_backend import use_linear_backend

    cls = getattr(sb3, config.algorithm)
    model = cls("MlpPolicy", env, policy_kwargs=policy_kwargs_of(config), seed=config.seed,
                device="cpu", tensorboard_log=tensorboard, verbose=0,
                **algorithm_kwargs(config))
    if config.prior is not None and config.algorithm in ON_POLICY:
        # A residual starts at zero: step 0 plays the prior exactly (plus exploration noise).
        with torch.no_grad():
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()
    use_linear_backend(model.policy, config.linear_backend)
    if config.start_from is not None:
        start_from_policy(model, config.start_from)
    if config.algorithm in ON_POLICY:
        with torch.no_grad():  # one σ per action dimension, or the same for all
            model.policy.log_std.copy_(torch.as_tensor(
                np.broadcast_to(config.log_std_init, model.policy.log_std.shape).copy(),
                dtype=model.policy.log_std.dtype))
    return model


def start_from_policy(model: Any, path: str | Path) -> None:
    """Load the weights of the policy file at ``path`` into ``model``'s policy; a file whose
    network differs (layers, features) raises a ParameterError naming ``start_from``."""
    from agents.learned import load_model

    stored = load_model(path).policy.state_dict()
    own = model.policy.state_dict()
    different = sorted(k for k in set(stored) | set(own)
                       if k not in stored or k not in own or stored[k].shape != own[k].shape)
    if different:
        raise ParameterError(f"TrainConfig.start_from: {path} holds another network than the "
                             f"config's (net_arch, features): {', '.join(different[:4])}"
                             + (" ..." if len(different) > 4 else ""))
    model.policy.load_state_dict(stored)


def load_for_resume(checkpoint: Path, config: TrainConfig, env: Any, tensorboard: str):
    """The model saved at ``checkpoint``, on ``env``, with ``config``'s algorithm settings
    (a resumed run may change them: they are recorded in its config.json)."""
    import stable_baselines3 as sb3

    stored = read_policy_info(checkpoint).get("algorithm", "PPO")
    if stored != config.algorithm:
        raise ParameterError(f"{checkpoint} holds a {stored} model, the run's config says "
                             f"{config.algorithm}")
    from agents.linear_backend import use_linear_backend

    model = getattr(sb3, config.algorithm).load(checkpoint, env=env, device="cpu",
                                                tensorboard_log=tensorboard,
                                                **algorithm_kwargs(config))
    use_linear_backend(model.policy, config.linear_backend)
    return model


def start_run_folder(config: TrainConfig, out: Path, *, resume: ResumePoint | None = None,
                     changes: dict | None = None, overwrite: bool = False) -> None:
    """Claim ``out`` for this run before any work: a new run needs it empty (or, with
    ``overwrite``, another run's, whose outputs are removed); a resumed run goes on in its
    own folder or starts a new one. config.json (the config in use) and run.json (the run's
    id and every resume, with what it changed) are written whole."""
    out = Path(out)
    own = resume is not None and resume.folder is not None and \
        resume.folder.resolve() == out.resolve()
    if not own:
        problem = new_run_problem(out, overwrite)
        if problem:
            raise ParameterError(problem)
        if out.is_dir():  # overwrite: another run's outputs go, nothing else
            for name in RUN_OUTPUTS:
                target = out / name
                if target.is_dir():
                    shutil.rmtree(target)
                elif target.exists():
                    target.unlink()
    out.mkdir(parents=True, exist_ok=True)
    now = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    if own and (out / "run.json").is_file():
        run = json.loads((out / "run.json").read_text())
    elif own:  # a run from before run.json
        run = {"id": uuid.uuid4().hex, "started": None, "resumes": []}
    else:
        run = {"id": uuid.uuid4().hex, "started": now, "resumes": []}
        if resume is not None:
            run["branched_from"] = str(resume.checkpoint)
    if resume is not None:
        run.setdefault("resumes", []).append({"at": now, "from": str(resume.checkpoint),
                                              "step": resume.step, "changed": changes or {}})
    _write_json(out / "config.json", config.to_dict())
    _write_json(out / "run.json", run)


def resume_command(out: Path) -> str:
    return f"python -m ubot_cli.train_strategy --resume {out}"


def train(config: TrainConfig, out: str | Path, resume: str | Path | ResumePoint | None = None,
          progress_bar: bool = True, *, overwrite: bool = False,
          changes: dict | None = None) -> dict:
    """Run (or resume) a training run into ``out``; returns a summary of it.

    Writes ``config.json`` (the config in use), ``run.json`` (the run's id, its resumes),
    TensorBoard logs under ``tb/``, ``checkpoints/``, ``league/``, ``evaluations.json``,
    ``best.zip`` and ``final.zip`` (policy files ``make_team`` plays). ``out`` must be
    new or empty unless it is the folder of the run resumed (``resume``: a
    :class:`ResumePoint`, or a path for :func:`resume_point`), or ``overwrite``.
    ``changes``: what the caller changed from the resumed run's config (recorded).

    Ctrl-C (KeyboardInterrupt) or SIGTERM (any BaseException that is not an Exception)
    while it trains saves a checkpoint, says on stderr how to resume, and is raised again.
    """
    import torch

    from agents.allocator import keep_freed_memory

    out = Path(out)
    if resume is not None and not isinstance(resume, ResumePoint):
        resume = resume_point(resume)
    start_run_folder(config, out, resume=resume, changes=changes, overwrite=overwrite)
    torch.set_num_threads(config.torch_threads)
    keep_freed_memory()  # the updates' tensors reuse the memory of the last ones
    from stable_baselines3.common.vec_env import VecMonitor

    from agents.training_env import make_team_vec_env

    # VecMonitor: SB3's own episode return and length per robot (rollout/ep_rew_mean)
    env = VecMonitor(make_team_vec_env(config.n_envs, opponent=config.opponent_at(0),
                                       seed=config.seed,
                                       processes=config.match_processes or None,
                                       **config.env_kwargs()))
    start = time.perf_counter()
    stopped = False
    try:
        if resume is not None:
            model = load_for_resume(resume.checkpoint, config, env, str(out / "tb"))
            start_step = model.num_timesteps
            stages_done = read_policy_info(resume.checkpoint).get(
                "stages_done", config.stages_due(start_step))
        else:
            model = build_model(config, env, str(out / "tb"))
            start_step = stages_done = 0
            if config.imitation_matches:
                clone_baseline(model, config, out)
        if config.rollout_workers:
            from agents.worker_rollouts import use_rollout_workers

            use_rollout_workers(model)
        callbacks = make_callbacks(config, out, start_step, stages_done)
        remaining = max(0, config.total_steps - start_step)
        try:
            model.learn(remaining, callback=callbacks, progress_bar=progress_bar,
                        reset_num_timesteps=resume is None, tb_log_name="run")
        except BaseException as stop:
            if isinstance(stop, Exception | SystemExit):
                raise
            stopped = True
            path = save_checkpoint(model, config, out)
            print(f"stopped at step {model.num_timesteps:,}: saved {path}; go on with: "
                  f"{resume_command(out)}", file=sys.stderr, flush=True)
            raise
        wall = time.perf_counter() - start
        final = save_policy_atomically(model, out / "final.zip", **config.policy_info(),
                                       steps=int(model.num_timesteps), wall_s=round(wall, 1),
                                       stages_done=stages_done_of(model))
    finally:
        _close(env, stopped)
    summary = {"final": str(final), "steps": int(model.num_timesteps), "wall_s": wall,
               "steps_per_s": (model.num_timesteps - start_step) / wall if wall else None}
    _write_json(out / "summary.json", summary)
    return summary


def _close(env: Any, stopped: bool = False) -> None:
    """Close the match processes; ones a Ctrl-C already ended must not hide why it stopped.

    ``stopped``: a Ctrl-C or SIGTERM ended the training (its checkpoint is saved). It may
    have come in the middle of a step, between two pipes' replies or inside one, and a
    vector env's ``close`` then waits for replies that never come (a stop test saw the run
    save its checkpoint and then hang at exit, once in about twenty runs): the match
    processes, which hold nothing to keep, are ended instead."""
    inner = env
    while inner is not None and not hasattr(inner, "processes"):
        inner = getattr(inner, "venv", None)
    from agents.match_processes import end_processes

    if stopped and inner is not None:
        end_processes(inner)
        return
    try:
        env.close()
    except (OSError, EOFError):  # a worker gone (BrokenPipe, ConnectionReset)
        if inner is not None:
            end_processes(inner)


__all__ = ["TrainConfig", "train", "build_model", "make_callbacks", "evaluate_policy",
           "resume_point", "resumed_config", "new_run_problem", "POLICY_INFO_KEY"]
