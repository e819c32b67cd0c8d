"""Playing an evaluation: N seeded matches of policy A against policy B on worker processes.

:func:`evaluate` plays every match of an :class:`EvaluationConfig` and returns
an :class:`EvaluationRun`: the records in match order and their
:class:`~agents.evaluation.EvaluationSummary`. It is what ``ubot_cli/evaluate.py``
runs, and what a training callback can call for a periodic evaluation against
the baseline::

    run = evaluate(EvaluationConfig("out/ppo/latest.zip", "baseline", matches=40), workers=2)
    run.summary.overall.score_rate

The matches come in pairs (:func:`~agents.evaluation.seed_of`,
:func:`~agents.evaluation.colour_of_a`): matches ``2j`` and ``2j + 1`` share
the seed ``seed + j``, so the same start, with A blue in the first and yellow
in the second; an odd last match is unpaired. Each match is played from
scratch (its own env, teams reset with its seed), so the results do not depend
on the number of workers or on the order the matches finish in. A policy file
is loaded once per worker and reused across that worker's matches (its team
keeps nothing between matches that ``reset`` does not set); scripted teams are
made fresh for every match.
"""

from __future__ import annotations

import functools
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from agents.evaluation import EvaluationSummary, MatchRecord, colour_of_a, seed_of, summarise
from agents.registry import TEAM_NAMES, make_team
from agents.team import SHIPPED_TEAM_FILES, TeamPolicy, codec_wish, play_match
from ubot_env.params import WorldParams
from ubot_env.referee import TEAMS, MatchRules
from ubot_env.soccer import UbotSoccer2v2
from ubot_env.video import write_video
from ubot_env.vision import VISION_PROFILES


@dataclass(frozen=True)
class EvaluationConfig:
    """What decides the matches: the two policies, how many, their seeds, the rules."""

    policy: str  # A: a specifier for agents.registry.make_team
    opponent: str  # B
    matches: int = 200
    seed: int = 0  # matches 2j and 2j + 1 use seed + j (A blue, then yellow)
    vision: str = "ssl"
    duration_s: float = 120.0  # s of match time
    robot: str | None = None  # a robot file every robot is (None: the design, with tolerances)

    def __post_init__(self) -> None:
        if isinstance(self.matches, bool) or not isinstance(self.matches, int) or self.matches < 1:
            raise ValueError(f"matches must be an integer >= 1 (got {self.matches!r})")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0 (got {self.seed!r})")
        if self.vision not in VISION_PROFILES:
            raise ValueError(f"vision must be one of {sorted(VISION_PROFILES)} "
                             f"(got {self.vision!r})")
        MatchRules(duration_s=self.duration_s)  # raises, naming duration_s, if impossible
        if self.robot is not None:
            from ubot_env.sysid.robot_file import read_robot_file

            read_robot_file(self.robot)  # raises, naming the file and what is wrong

    @property
    def paired(self) -> bool:
        """Whether every match has its colour-swapped twin (N even)."""
        return self.matches % 2 == 0


@dataclass(frozen=True)
class GifRequest:
    """Render a match to a GIF."""

    path: Path
    fps: float = 5.0  # frames kept per second of match time
    speed: float = 2.0  # playback speed (2: twice real time)
    pixels_per_metre: float = 40.0

    def __post_init__(self) -> None:
        for name in ("fps", "speed", "pixels_per_metre"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"GIF {name} must be a positive number (got {value!r})")


def policy_label(spec: str) -> str:
    """A short name for a policy specifier: ``baseline``, or a file's stem (``ppo_mlp``)."""
    return Path(spec).stem or spec


def match_env_settings(*teams: object) -> dict:
    """The ``UbotSoccer2v2`` settings the teams (blue first, then yellow) need to play as
    they were made to.

    A learned policy carries them in its ``info`` (read from its file): how its
    actions are read (``relative_targets``, ``relative_reach``) and how often it
    decides (``decision_s``, as firmware ticks); scripted teams read absolute targets.
    Where the two teams read their actions differently, the settings are per team
    (``{"blue": ..., "yellow": ...}``). Two teams that decide at different periods
    cannot share a match: ValueError.
    """
    tick_s = WorldParams().timing.tick_ms / 1000.0
    settings: dict = {}
    for team in teams:
        info = getattr(team, "info", None)
        if not isinstance(info, dict) or info.get("decision_s") is None:
            continue
        ticks = round(info["decision_s"] / tick_s)
        if ticks < 1 or abs(ticks * tick_s - info["decision_s"]) > 1e-9:
            raise ValueError(f"{team!r} decides every {info['decision_s']} s, not a whole "
                             f"number of {tick_s} s ticks")
        if settings.setdefault("decision_ticks", ticks) != ticks:
            raise ValueError(f"the two teams need different decision_ticks: "
                             f"{settings['decision_ticks']!r} and {ticks!r} ({team!r})")
    wishes = [codec_wish(team) for team in teams]
    if len(set(wishes)) == 1:
        relative, reach = wishes[0]
        if relative:
            settings.update(relative_targets=True, relative_reach=reach)
    elif len(teams) == 2:
        settings["relative_targets"] = dict(zip(TEAMS, (w[0] for w in wishes), strict=True))
        settings["relative_reach"] = dict(zip(TEAMS, (w[1] for w in wishes), strict=True))
    else:
        raise ValueError(f"match_env_settings takes a match's two teams (got {len(teams)})")
    return settings


# --- in a worker ------------------------------------------------------------------------------
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def _limit_threads() -> None:
    """Worker initializer: one thread per worker, so N workers share N cores without
    oversubscribing them. The variables reach libraries loaded later (torch, when a policy
    file is first loaded); torch already loaded (by the caller's main module) is told
    directly. numpy is loaded before this runs, but its small arrays here use one thread."""
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"
    _limit_torch_threads()


def _limit_torch_threads() -> None:
    torch = sys.modules.get("torch")
    if torch is not None and torch.get_num_threads() != 1:
        torch.set_num_threads(1)


@functools.lru_cache(maxsize=4)
def _loaded_policy(spec: str, role: str, stamp: tuple[int, int]) -> TeamPolicy:
    """A policy file's team, loaded once per worker process. ``role`` ("A" or "B") keeps
    the two sides apart when both play the same file; ``stamp`` (mtime, size) makes a file
    rewritten in place (a training checkpoint) load again."""
    del role, stamp  # cache keys only
    return make_team(spec)


def match_team(spec: str, role: str) -> TeamPolicy:
    """The team for ``spec`` in one match: a policy file's from this process's cache, a
    scripted one (``baseline``, ``still``, ``random``) made fresh. ``play_match`` resets it."""
    if spec in SHIPPED_TEAM_FILES:  # a shipped policy file: cached like any other
        from agents.learned import SHIPPED_POLICIES

        spec = str(SHIPPED_POLICIES[spec])
    elif spec in TEAM_NAMES:
        return make_team(spec)
    try:
        stamp = _stamp(spec)
    except OSError:
        return make_team(spec)  # make_team says what is wrong with it
    return _loaded_policy(spec, role, stamp)


def _stamp(spec: str) -> tuple[int, int]:
    """(mtime, size) of a policy file; of a policy folder (an RLlib checkpoint), the newest
    mtime and the total size of the files in it, so a checkpoint saved again loads again."""
    status = os.stat(spec)
    if not os.path.isdir(spec):
        return status.st_mtime_ns, status.st_size
    files = [os.stat(os.path.join(root, name)) for root, _, names in os.walk(spec)
             for name in names]
    return (max([status.st_mtime_ns, *(f.st_mtime_ns for f in files)]),
            sum(f.st_size for f in files))


def play_evaluation_match(config: EvaluationConfig, index: int,
                          gif: GifRequest | None = None) -> tuple[MatchRecord, int]:
    """Play match ``index`` of ``config`` on a fresh env (seed ``seed_of(index)``, A's colour
    ``colour_of_a(index)``); returns its record and the number of GIF frames written (0
    without ``gif``). A GIF that cannot be written raises."""
    record, frames, gif_error = _play_and_render(config, index, gif)
    if gif_error is not None:
        raise OSError(gif_error)
    return record, frames


def _play_and_render(config: EvaluationConfig, index: int,
                     gif: GifRequest | None) -> tuple[MatchRecord, int, str | None]:
    """:func:`play_evaluation_match`, with a GIF failure returned (its message) rather than
    raised: the match's result is kept either way."""
    colour = colour_of_a(index)
    a, b = match_team(config.policy, "A"), match_team(config.opponent, "B")
    _limit_torch_threads()  # a policy file just loaded torch: the workers share the cores
    blue, yellow = (a, b) if colour == "blue" else (b, a)
    env = UbotSoccer2v2(rules=MatchRules(duration_s=config.duration_s), vision=config.vision,
                        **match_env_settings(blue, yellow),
                        **({"robots": config.robot} if config.robot else {}),
                        **({"pixels_per_metre": gif.pixels_per_metre} if gif else {}))
    frames: list[np.ndarray] = []
    on_step = None
    if gif is not None:
        keep_every = max(1, round(1000.0 / (gif.fps * env.decision_ms)))
        names = {colour: policy_label(config.policy),
                 TEAMS[1 - TEAMS.index(colour)]: policy_label(config.opponent)}
        steps = 0

        def on_step(env_: UbotSoccer2v2, infos: dict) -> None:
            nonlocal steps
            steps += 1
            if steps % keep_every == 0:
                (goals_blue, goals_yellow), t = env_.score, infos["blue_0"]["match_time_s"]
                frames.append(env_.render_frame(
                    f"{names['blue']} (blue) {goals_blue} : {goals_yellow} (yellow) "
                    f"{names['yellow']}   {t:5.1f} s"))
    try:
        result = play_match(env, blue, yellow, seed=seed_of(index, config.seed),
                            on_step=on_step)
    finally:
        env.close()
    record = MatchRecord.of(index, colour, result)
    if gif is not None and frames:
        kept_fps = 1000.0 / (keep_every * env.decision_ms)  # what was kept, not what was asked
        try:
            write_video(gif.path, frames, kept_fps * gif.speed)
        except Exception as error:  # the match counts; the caller says the GIF failed
            return record, 0, f"{gif.path}: {type(error).__name__}: {error}"
    return record, len(frames), None


# --- the evaluation ---------------------------------------------------------------------------
@dataclass(frozen=True)
class EvaluationRun:
    """What :func:`evaluate` played, and what it says."""

    records: list[MatchRecord]  # in match order
    summary: EvaluationSummary  # of the records (bootstrap seeded by config.seed)
    env_settings: dict  # what the teams asked of the env (match_env_settings)
    gif_frames: int  # frames in the GIF of match 0 (0: none written)
    wall_s: float  # s of wall time, pool start and shutdown included
    gif_error: str | None = None  # why the GIF could not be written (None: it was, or none)


def evaluate(config: EvaluationConfig, workers: int = 2, *, gif: GifRequest | None = None,
             on_record: Callable[[MatchRecord], None] | None = None,
             confidence: float = 0.95, bootstrap_resamples: int = 10_000,
             done: Sequence[MatchRecord] = ()) -> EvaluationRun:
    """Play every match of ``config`` on ``workers`` processes (the GIF of match 0 too, when
    ``gif`` is given) and summarise them at ``confidence`` (intervals; the bar is always at
    95 %) with ``bootstrap_resamples`` resamples of the mean goal difference.

    ``on_record`` runs in this process, in this thread, with each record as its match
    ends (completion order, not match order). Both teams are made here first, so a bad
    specifier, or two teams that cannot share a match, fail before any worker starts.

    Each call starts its own pool and closes it before returning, so it can be called
    again and again from one process (a training callback). The workers are spawned
    (fresh interpreters: safe beside torch, whose thread pools can deadlock after a fork),
    so, as for any spawned process, the caller's main module must be import-safe (its
    work under ``if __name__ == "__main__":``). Even one worker is a process of its own,
    so every match runs under the same settings.

    ``done``: records of matches already played (an evaluation resumed): they are not
    played again (nor given to ``on_record``) and count in the summary; no GIF unless match
    0 is played now. A GIF that cannot be written loses no match: ``gif_error`` says why.
    Ctrl-C or SIGTERM ends the workers at once (what ``on_record`` got is what finished).
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1 (got {workers!r})")
    if not (isinstance(confidence, int | float) and 0.0 < confidence < 1.0):
        raise ValueError(f"confidence must be a number strictly between 0 and 1 "
                         f"(got {confidence!r})")
    if (isinstance(bootstrap_resamples, bool) or not isinstance(bootstrap_resamples, int)
            or bootstrap_resamples < 1):
        raise ValueError(f"bootstrap_resamples must be an integer >= 1 "
                         f"(got {bootstrap_resamples!r})")
    start = time.perf_counter()
    env_settings = match_env_settings(make_team(config.policy), make_team(config.opponent))
    records: list[MatchRecord | None] = [None] * config.matches
    for record in done:
        if not (isinstance(record, MatchRecord) and 0 <= record.index < config.matches):
            raise ValueError(f"done holds a record that is no match of this evaluation "
                             f"({record!r})")
        records[record.index] = record
    todo = [i for i, r in enumerate(records) if r is None]
    gif_frames, gif_error = 0, None
    pool = ProcessPoolExecutor(max(1, min(workers, len(todo))),
                               mp_context=get_context("spawn"), initializer=_limit_threads)
    try:
        futures = [pool.submit(_play_and_render, config, i, gif if i == 0 else None)
                   for i in todo]
        for future in as_completed(futures):
            record, frames, error = future.result()  # a worker's exception is raised here
            records[record.index] = record
            gif_frames, gif_error = max(gif_frames, frames), gif_error or error
            if on_record is not None:
                on_record(record)
    except BaseException as stop:
        if not isinstance(stop, Exception):  # Ctrl-C, SIGTERM: no match is waited for
            for process in list((getattr(pool, "_processes", None) or {}).values()):
                process.terminate()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    played = [r for r in records if r is not None]
    summary = summarise(played, confidence, bootstrap_resamples, config.seed)
    return EvaluationRun(played, summary, env_settings, gif_frames, time.perf_counter() - start,
                         gif_error)
