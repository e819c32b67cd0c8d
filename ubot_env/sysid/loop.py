"""The sim-to-real loop on one robot: identify it, tune gains for what was identified, apply
them over its link, and measure what they do on the robot itself.

    identify (``experiment`` + ``fit``) -> robot.json (``robot_file``)
      -> tune on robot.json (``ubot_env.tuning.search``: what ``ubot-tune --robot`` runs)
      -> send the gains to the robot over its link (``teamserver.tuning_session``)
      -> the tuning experiment and the paper's Section 4 moves on the robot

:func:`identify` calibrates a robot behind a link (here a hidden simulated one);
:func:`tune` searches gains for a robot file, or for the design (what a user gets without
calibrating); :func:`score_on_robot` applies a gain set to the hidden robot over its link
and runs the tuning experiment there on fresh seeds, and :func:`section4_on_robot` runs the
Section 4 moves with them. ``ubot_cli.bench_sim_to_real`` runs the loop over hidden robots.

The search is small on purpose (the issue asks for it on ten robots, three times each, on
two cores): the wheel loops' three gains (``kp``, ``ki``, ``kff``, shared by the three
wheels), which are what the identified motor constants, resistances, friction and inertia
decide, by CMA-ES started from the firmware's defaults with a fixed seed, on fixed episode
seeds. The same sampler seed for every model makes the three searches comparable: where two
models agree, they take the same path.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from controllers.config import FirmwareConfig, Gains
from controllers.pid import PidGains
from teamserver.tuning_session import LinkTuningSession
from ubot_env.arena import Arena
from ubot_env.manufacturing import ManufacturingTolerances
from ubot_env.params import RobotParams
from ubot_env.section4 import move_protocol

MODE = "wheel"  # the loops the identified plant decides
TUNE_SEEDS = (0, 1)  # episodes per trial (vision noise, link jitter, boot timing)
CHECK_SEEDS = (100, 101, 102, 103, 104)  # fresh episodes for the score on the robot
TRIALS = 40  # per search, the defaults' trial included
SAMPLER_SEED = 7
# Where the benchmarks start a fit: this far from the design, as factors on the drive model's
# parameters (the hidden robots' friction, backlash and body inertia are the design's, so a
# fit started at the design would start at the truth).
START_OFF = {"P_K": 1.05, "P_R": 0.9, "P_COULOMB": 1.3, "P_INERTIA": 1.2, "P_BACKLASH": 0.7}


def exact(robot: RobotParams) -> RobotParams:
    """``robot`` built exactly as it says (no manufacturing spread drawn on top)."""
    return replace(robot, tolerances=ManufacturingTolerances.none())


def identify(hidden: RobotParams, index: int, design: RobotParams, vision: str,
             start_off: Mapping[str, float] | None = None) -> tuple[RobotParams, dict]:
    """Calibrate ``hidden`` over its link and vision, as ``ubot-calibrate --sim-random``
    does: the calibrated robot (built exactly) and what it took (``on_robot_s``, the
    ``arena``, its ``record``, the ``fit`` and the fit's wall time ``fit_s``)."""
    import time

    from ubot_env.sysid import drive_model as dm
    from ubot_env.sysid import experiment, fit

    arena, runner = experiment.sim_robot(hidden, seed=1000 + index, vision=vision)
    start_ms = arena.time_ms
    record = runner.run(experiment.CALIBRATION_PLAN)
    start = dm.params_for(design)
    for name, factor in (start_off or {}).items():
        column = getattr(dm, name)
        width = 3 if name in ("P_K", "P_R") else 1
        start[column:column + width] *= factor
    wall = time.perf_counter()
    result = fit.fit_record(record, design, start=start)
    return fit.calibrated_robot(result, design), {
        "on_robot_s": (arena.time_ms - start_ms) / 1000, "arena": arena, "record": record,
        "fit": result, "fit_s": time.perf_counter() - wall}


@dataclass
class TunedGains:
    """The best gains a search found, on the model it searched."""

    gains: dict[str, PidGains]
    model_cost: float  # mean cost on the model's own seeds (TUNE_SEEDS)
    trials: int


def tune(robot_file: str | Path | None, vision: str, trials: int = TRIALS,
         seeds: Sequence[int] = TUNE_SEEDS, sampler_seed: int = SAMPLER_SEED) -> TunedGains:
    """Search the wheel gains for the robot in ``robot_file`` (None: the design, with its
    manufacturing spread drawn per episode, as ``ubot-tune`` without ``--robot``)."""
    import optuna

    from ubot_env.tuning import search

    setup = search.SearchSetup(mode=MODE, vision=vision, seeds=tuple(seeds),
                               robot=None if robot_file is None else str(robot_file))
    env = setup.make_env()
    defaults = {loop: FirmwareConfig().gains.of(loop) for loop in env.gain_space.loops}
    start = env.gain_space.values_of(dataclasses.replace(Gains(), **defaults))
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=search.make_sampler("cmaes", sampler_seed, start))
    search.enqueue_baselines(study, setup, {"default": defaults})
    study.optimize(search.objective(env, setup.seeds), n_trials=trials)
    best = study.best_trial
    return TunedGains(search.trial_gains(best), float(best.value), len(study.trials))


def score_on_robot(hidden: RobotParams, gains: Mapping[str, PidGains], vision: str,
                   seeds: Sequence[int] = CHECK_SEEDS) -> dict:
    """``gains`` sent to the hidden robot over its link, then the tuning experiment run on
    it on fresh seeds: the mean and worst cost, and the mean of each term."""
    from ubot_env.tuning.env import UbotPidTuning
    from ubot_env.tuning.search import evaluate

    env = UbotPidTuning(mode=MODE, vision=vision, robot=exact(hidden))
    cost, info = evaluate(env, gains, seeds)
    return {"cost": cost, "worst": info["worst"], "terms": info["terms"]}


def section4_on_robot(hidden: RobotParams, gains: Mapping[str, PidGains], vision: str,
                      tries: int = 10, seed: int = 2015) -> dict:
    """The robot boots with the default firmware; the team server sends ``gains`` over
    the link (and reads them back), then runs the Section 4 moves: the worst times."""
    from teamserver.tuning_features import MoveOutcome, MoveSummary
    from ubot_env.tuning.report import MOVE_TIMEOUT

    arena = Arena([exact(hidden)], vision=vision)
    arena.reset(seed=seed, poses=[(0.0, 0.0, 0.0)])
    session = LinkTuningSession.for_arena(arena)
    session.hold(1000)
    for loop, g in gains.items():
        session.set_gains(loop, g)  # waits for the robot's echo of exactly these gains
        if session.read_gains(loop) != g:
            raise RuntimeError(f"the robot runs other {loop} gains than it was sent")
    session.close()
    trials = move_protocol(arena, 0.5, tries, seed) + move_protocol(arena, 4.0, tries, seed + 1)
    s = MoveSummary.of([MoveOutcome.from_trial(t) for t in trials], MOVE_TIMEOUT, MOVE_TIMEOUT)
    return {"short_time": s.short_time, "long_time": s.long_time,
            "short_reached": s.short_reached, "long_reached": s.long_reached,
            "tries": tries, "meets_paper": bool(s.meets_paper)}


def gains_json(gains: Mapping[str, PidGains]) -> dict:
    return {loop: dataclasses.asdict(g) for loop, g in gains.items()}


def write_json(path: Path, data: object) -> None:
    path.write_text(json.dumps(data, indent=1))
