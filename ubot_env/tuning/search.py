"""Optuna search over ``UbotPidTuning``: the objective, the samplers, the shared study and
its worker processes. Needs the ``tune`` extra (optuna; cmaes for CMA-ES).

A study lives in an Optuna storage: SQLite by default, so a search resumes where it
stopped and several worker processes on one machine share it; any Optuna storage URL
(``postgresql://user:pw@host/db``) lets workers on many machines share one. The study
keeps what it searches (mode, vision, seeds) in its user attributes, so every worker that
joins it evaluates the same objective.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import optuna

from controllers.config import Gains
from controllers.pid import PidGains
from ubot_env.files import unwritable
from ubot_env.tuning.env import UbotPidTuning

SAMPLERS = ("tpe", "cmaes")


class StudyMismatch(ValueError):
    """The study named already searches another setup (mode, vision, seeds...)."""


@dataclass(frozen=True)
class SearchSetup:
    """What a study searches; stored in the study so all its workers agree."""

    mode: str = "all"
    vision: str = "lab"
    seeds: tuple[int, ...] = (0, 1, 2)  # episodes per trial: the same seeds for every trial
    randomise: bool = False  # RobotVariation.randomise
    shaping: bool = False  # also search the firmware's set-point shaping (flashed at boot)
    # A robot file to tune for (None: the design). A study is for one robot: it compares the
    # file's contents (robot_digest, sha256), not where the file lies.
    robot: str | None = dataclasses.field(default=None, compare=False)
    robot_digest: str | None = None

    def __post_init__(self) -> None:
        if self.robot is None:
            return
        import hashlib
        from pathlib import Path

        from controllers.param_checks import ParameterError
        from ubot_env.sysid.robot_file import read_robot_file

        read_robot_file(self.robot)  # raises, naming the file and what is wrong
        digest = hashlib.sha256(Path(self.robot).read_bytes()).hexdigest()
        if self.robot_digest is not None and self.robot_digest != digest:
            raise ParameterError(f"robot file {self.robot}: changed since the study began "
                                 f"(its digest was {self.robot_digest[:12]}...)")
        object.__setattr__(self, "robot_digest", digest)

    def to_attrs(self) -> dict:
        return {"mode": self.mode, "vision": self.vision, "seeds": list(self.seeds),
                "randomise": self.randomise, "shaping": self.shaping,
                "robot": self.robot, "robot_digest": self.robot_digest}

    @classmethod
    def from_attrs(cls, attrs: Mapping) -> SearchSetup:
        return cls(attrs["mode"], attrs["vision"], tuple(attrs["seeds"]),
                   bool(attrs.get("randomise", False)), bool(attrs.get("shaping", False)),
                   robot=attrs.get("robot"), robot_digest=attrs.get("robot_digest"))

    def make_env(self) -> UbotPidTuning:
        from ubot_env.tuning.env import RobotVariation
        robot = None
        if self.robot is not None:
            from ubot_env.sysid.robot_file import read_robot_file

            robot = read_robot_file(self.robot)
        return UbotPidTuning(mode=self.mode, vision=self.vision,
                             variation=RobotVariation(randomise=self.randomise),
                             shaping=self.shaping, robot=robot)


def evaluate(env: UbotPidTuning, gains: Mapping[str, PidGains],
             seeds: Sequence[int], limits: Mapping[str, float] | None = None
             ) -> tuple[float, dict]:
    """Mean cost of ``gains`` (and set-point shaping ``limits``, flashed at boot) over one
    episode per seed, and the mean of each cost term."""
    costs, terms, meets = [], {}, []
    for seed in seeds:
        env.reset(seed=int(seed))
        _, cost, info = env.run_experiment(gains, limits)
        costs.append(cost)
        for k, v in info.get("terms", {}).items():
            terms[k] = terms.get(k, 0.0) + v / len(seeds)
        meets.append(bool(info.get("meets_paper", True)))
    return float(np.mean(costs)), {"terms": terms, "meets_paper": all(meets),
                                   "worst": float(np.max(costs))}


def objective(env: UbotPidTuning, seeds: Sequence[int]):
    """The Optuna objective: suggest each gain of the env's mode in its range (log where
    the env's action is log-scaled), evaluate the gains on ``seeds``."""
    space = env.gain_space

    def run(trial: optuna.Trial) -> float:
        values = {name: trial.suggest_float(name, r.low, r.high, log=r.log)
                  for name, r in space.parameters}
        gains = space.gains(values)
        limits = space.limits(values)
        cost, info = evaluate(env, gains, seeds, limits or None)
        trial.set_user_attr("gains", {loop: dataclasses.asdict(g) for loop, g in gains.items()})
        trial.set_user_attr("limits", limits)
        trial.set_user_attr("terms", info["terms"])
        trial.set_user_attr("meets_paper", info["meets_paper"])
        return cost

    return run


def tpe_sampler(**options):
    """optuna's TPE sampler with ``options``, without optuna's ExperimentalWarning: this
    project picks ``multivariate`` and ``constant_liar`` on purpose, and optuna before 5.0
    (inside the supported range; 4.8 measured) warns of each at every start of a tool."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.samplers.TPESampler(**options)


def make_sampler(name: str, seed: int, start: Mapping[str, float] | None = None):
    """TPE (default; multivariate, constant liar so parallel workers spread out) or CMA-ES
    (started from ``start``, the default gains, if given)."""
    if name == "tpe":
        return tpe_sampler(seed=seed, multivariate=True, constant_liar=True,
                           n_startup_trials=16)
    if name == "cmaes":
        return optuna.samplers.CmaEsSampler(x0=dict(start) if start else None, sigma0=None,
                                            seed=seed, n_startup_trials=0,
                                            warn_independent_sampling=False)
    raise ValueError(f"sampler must be one of {SAMPLERS}, got {name!r}")


def shown_url(url: str) -> str:
    """``url`` as a message may show it: without its password."""
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError

    try:
        return make_url(url).render_as_string(hide_password=True)
    except ArgumentError:
        return url


def storage_problem(url: str, *, shared: bool = True) -> str | None:
    """Why ``url`` cannot hold a study, or None; looked at without connecting or creating
    anything (a server that does not answer is found when the study opens). ``shared``: worker
    processes must reach the same database, which an in-memory SQLite one is not."""
    import os
    from pathlib import Path

    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError, NoSuchModuleError

    try:
        parsed = make_url(url)
    except ArgumentError:
        return f"{url!r} is not a database URL (e.g. sqlite:///out/study.db, " \
               f"postgresql://user:pw@host/db)"
    url = shown_url(url)  # a message never shows a password
    try:
        dialect = parsed.get_dialect()
    except NoSuchModuleError:
        return f"{url!r}: no database kind {parsed.drivername!r} (e.g. sqlite, postgresql, mysql)"
    try:
        dialect.import_dbapi()
    except ImportError as error:
        return f"{url!r}: the driver for {parsed.drivername} is not installed ({error})"
    if parsed.get_backend_name() != "sqlite":
        return None
    database = parsed.database or ""
    if database in ("", ":memory:") or database.startswith("file::memory:"):
        return (f"{url!r} is an in-memory database, which worker processes cannot share: "
                f"give a file, sqlite:///PATH") if shared else None
    path = Path(database)
    if path.is_dir():
        return f"{url!r}: {path} is a folder, not a database file"
    if path.exists():
        if not os.access(path, os.R_OK | os.W_OK):
            return f"{url!r}: {path} is not writable"
        with path.open("rb") as file:
            head = file.read(16)
        if head and head != b"SQLite format 3\x00":
            return f"{url!r}: {path} is not an SQLite database"
        return None
    folder = path.parent
    if not folder.is_dir():
        return f"{url!r}: the folder {folder} does not exist (SQLite does not make it)"
    why = unwritable(folder)
    return f"{url!r}: the folder {folder} is not writable ({why})" if why else None


def storage_for(url: str) -> optuna.storages.BaseStorage:
    """An RDB storage for ``url``; SQLite waits for a busy database instead of failing,
    since several workers write to it."""
    kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {}
    return optuna.storages.RDBStorage(url, engine_kwargs=kwargs)


def open_study(url: str, name: str, setup: SearchSetup, sampler: str = "tpe",
               seed: int = 0) -> optuna.Study:
    """Create the study or join it. A new study records ``setup``; joining one that
    recorded another setup raises, naming the difference."""
    env = setup.make_env()
    study = optuna.create_study(
        storage=storage_for(url), study_name=name, direction="minimize", load_if_exists=True,
        sampler=make_sampler(sampler, seed, env.gain_space.values_of(Gains())))
    attrs = study.user_attrs.get("setup")
    if attrs is None:
        study.set_user_attr("setup", setup.to_attrs())
    elif SearchSetup.from_attrs(attrs) != setup:
        raise StudyMismatch(f"study {name!r} searches {attrs}, not {setup.to_attrs()}: "
                         "use its settings, or another --study name")
    return study


def enqueue_baselines(study: optuna.Study, setup: SearchSetup,
                      baselines: Mapping[str, Mapping[str, PidGains]]) -> None:
    """Queue the baselines as the study's first trials (only in an empty study), each
    projected into the search ranges: the search starts from what it must beat."""
    if study.trials:
        return
    space = setup.make_env().gain_space
    for name, gains in baselines.items():
        full = dataclasses.replace(Gains(), **dict(gains))
        values = space.values_of(full)
        clipped = {k: min(max(v, r.low), r.high)
                   for (k, r), v in zip(space.parameters, values.values(), strict=True)}
        study.enqueue_trial(clipped, user_attrs={"baseline": name})


def run_waiting(study: optuna.Study, setup: SearchSetup) -> None:
    """Run the queued trials (the baselines) here, before workers start: on SQLite two
    workers can pop the same queued trial, and the second then fails to report it."""
    waiting = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.WAITING,))
    if waiting:
        study.optimize(objective(setup.make_env(), setup.seeds), n_trials=len(waiting))


def run_worker(url: str, name: str, trials: int, sampler: str, seed: int) -> None:
    """One worker process: join the study and run trials until it holds ``trials``
    finished ones (all workers together)."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name=name, storage=storage_for(url))
    setup = SearchSetup.from_attrs(study.user_attrs["setup"])
    env = setup.make_env()
    study.sampler = make_sampler(sampler, seed, env.gain_space.values_of(Gains()))
    done = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL)
    if len(study.get_trials(deepcopy=False, states=done)) >= trials:
        return
    study.optimize(objective(env, setup.seeds), n_trials=None,
                   callbacks=[optuna.study.MaxTrialsCallback(trials, states=done)],
                   catch=(RuntimeError,))


def trial_gains(trial: optuna.trial.FrozenTrial) -> dict[str, PidGains]:
    """A trial's gains, exactly as the env sent them."""
    return {loop: PidGains(**g) for loop, g in trial.user_attrs["gains"].items()}


def trial_limits(trial: optuna.trial.FrozenTrial) -> dict[str, float]:
    """A trial's set-point shaping (empty when the study does not search it)."""
    return dict(trial.user_attrs.get("limits") or {})


def validated_best(study: optuna.Study, setup: SearchSetup, candidates: int,
                   seeds: Sequence[int]) -> tuple[optuna.trial.FrozenTrial, float, dict]:
    """The best of the study's ``candidates`` best trials on fresh ``seeds``.

    The best search value is biased low: among hundreds of noisy evaluations the winner is
    partly the luckiest. Scoring a few of the best again on seeds no trial saw picks on
    merit. Returns the trial, its validation cost and every candidate's (by trial number).
    """
    done = sorted((t for t in study.trials if t.value is not None and "gains" in t.user_attrs),
                  key=lambda t: t.value)[:max(1, candidates)]
    env = setup.make_env()
    costs = {t.number: evaluate(env, trial_gains(t), seeds, trial_limits(t) or None)[0]
             for t in done}
    best = min(done, key=lambda t: costs[t.number])
    return best, costs[best.number], costs


def finished(study: optuna.Study) -> int:
    return len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)))


def best_value(study: optuna.Study) -> float:
    try:
        return float(study.best_value)
    except ValueError:
        return math.nan
