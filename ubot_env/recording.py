"""Record a ``UbotSoccer2v2`` episode, and replay it to the same states, byte for byte.

:class:`EpisodeRecorder` wraps an env (everything not its own goes through to the env, so
``agents.team.play_match(recorder, ...)`` plays a recorded match) and keeps, for the reset
and for every step: the actions the env took, the vision frames as the team servers
received them, the bytes each team-server client wrote (command packets) and read (status
packets) on its link, then the observations, rewards and ``state()``; and once, the env's
configuration and the seed. It observes without steering: each new ``Arena`` reaches it
through ``UbotSoccer2v2.arena_listeners``; it adds a frame listener and wraps each
client's transport in a pass-through that notes the bytes.

:func:`replay` rebuilds the env from a :class:`Recording` (its config and seed), feeds
the recorded actions and compares everything, step by step, reporting the first
:class:`Divergence`. Recordings save as gzipped JSON (floats round-trip exactly; bytes as
latin-1 text).
"""

from __future__ import annotations

import dataclasses
import gzip
import importlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ubot_env.arena import Arena
from ubot_env.soccer import UbotSoccer2v2
from ubot_env.vision import VisionFrame

RECORDING_VERSION = 1
# Only these packages' dataclasses are rebuilt from a file's config.
_TRUSTED_MODULES = ("ubot_env.", "controllers.")


# --- the env's configuration, as data -------------------------------------------------------
def env_config(env: UbotSoccer2v2) -> dict[str, Any]:
    """The constructor arguments that rebuild ``env`` (rendering aside)."""
    arena = env._arena_args
    codecs = {team: env.codec_of(team) for team in ("blue", "yellow")}
    relative = {team: codec.relative for team, codec in codecs.items()}
    reach = {team: codec.reach or 1.0 for team, codec in codecs.items()}
    same = codecs["blue"] == codecs["yellow"]
    return {"rules": env.rules, "reward_weights": env.reward_weights,
            "decision_ticks": env.decision_ticks, "vision": arena["vision"],
            "relative_targets": relative["blue"] if same else relative,
            "relative_reach": reach["blue"] if same else reach,
            "command_rate": arena["command_rate"], "dribbler_level": env.dribbler_level,
            "robots": list(arena["robots"]), "world": arena["world"], "link": arena["link"],
            "firmware": arena["firmware"], "warmup_ticks": env.warmup_ticks}


def to_data(value: Any) -> Any:
    """Frozen dataclasses, tuples and dicts as JSON-able data, tagged to come back."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        cls = type(value)
        return {"__dataclass__": f"{cls.__module__}:{cls.__qualname__}",
                "fields": {f.name: to_data(getattr(value, f.name))
                           for f in dataclasses.fields(value) if f.init}}
    if isinstance(value, tuple):
        return {"__tuple__": [to_data(v) for v in value]}
    if isinstance(value, list):
        return [to_data(v) for v in value]
    if isinstance(value, Mapping):
        return {"__dict__": [[to_data(k), to_data(v)] for k, v in value.items()]}
    if isinstance(value, np.ndarray):
        return [to_data(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise TypeError(f"cannot record a {type(value).__name__} in an env config ({value!r})")


def from_data(data: Any) -> Any:
    if isinstance(data, list):
        return [from_data(v) for v in data]
    if isinstance(data, dict):
        if "__tuple__" in data:
            return tuple(from_data(v) for v in data["__tuple__"])
        if "__dict__" in data:
            return {from_data(k): from_data(v) for k, v in data["__dict__"]}
        if "__dataclass__" in data:
            module, _, name = data["__dataclass__"].partition(":")
            if not module.startswith(_TRUSTED_MODULES):
                raise ValueError(f"recording names a class outside ubot_env/controllers: "
                                 f"{data['__dataclass__']}")
            cls: Any = importlib.import_module(module)
            for part in name.split("."):
                cls = getattr(cls, part)
            return cls(**{k: from_data(v) for k, v in data["fields"].items()})
        return {k: from_data(v) for k, v in data.items()}
    return data


def _frame_data(frame: VisionFrame) -> list:
    return [frame.frame_number, frame.capture_ms, frame.arrival_ms,
            [None if p is None else list(p) for p in frame.robots],
            None if frame.ball is None else list(frame.ball)]


# --- recording ------------------------------------------------------------------------------
@dataclass
class StepRecord:
    """What one ``reset`` (step 0) or ``step`` did. Bytes are latin-1 text."""

    actions: dict[str, list[float]]
    frames: list[list] = field(default_factory=list)  # [number, capture, arrival, robots, ball]
    commands: list[list[str]] = field(default_factory=list)  # per robot, each write
    statuses: list[list[str]] = field(default_factory=list)  # per robot, each non-empty read
    observations: dict[str, list[float]] = field(default_factory=dict)
    rewards: dict[str, float] = field(default_factory=dict)
    state: list[float] = field(default_factory=list)
    ended: bool = False


@dataclass
class Recording:
    config: dict[str, Any]  # to_data(env_config(env))
    seed: int | None
    options: Any  # to_data(reset options)
    steps: list[StepRecord]
    version: int = RECORDING_VERSION

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with gzip.open(path, "wt", encoding="utf-8") as f:
            json.dump(dataclasses.asdict(self), f, separators=(",", ":"))
        return path

    @classmethod
    def load(cls, path: str | Path) -> Recording:
        with gzip.open(path, "rt", encoding="utf-8") as f:
            data = json.load(f)
        if data.get("version") != RECORDING_VERSION:
            raise ValueError(f"{path}: recording version {data.get('version')!r}, this code "
                             f"reads {RECORDING_VERSION}")
        steps = [StepRecord(**s) for s in data.pop("steps")]
        return cls(steps=steps, **data)


class _RecordingTransport:
    """A client's transport that notes what passes, and changes nothing."""

    __slots__ = ("inner", "recorder", "robot")

    def __init__(self, inner: Any, recorder: EpisodeRecorder, robot: int) -> None:
        self.inner, self.recorder, self.robot = inner, recorder, robot

    def write(self, data: bytes) -> None:
        self.recorder._current.commands[self.robot].append(data.decode("latin-1"))
        self.inner.write(data)

    def read(self) -> bytes:
        data = self.inner.read()
        if data:
            self.recorder._current.statuses[self.robot].append(data.decode("latin-1"))
        return data

    def ready(self) -> bool:
        return self.inner.ready()


class EpisodeRecorder:
    """Records the episodes played on ``env``; use it as the env (``reset``, ``step``)."""

    def __init__(self, env: UbotSoccer2v2) -> None:
        self.env = env
        self.config = to_data(env_config(env))
        self.recording: Recording | None = None
        self._current = StepRecord({})  # what bytes and frames go into now
        self._fresh()
        env.arena_listeners.append(self._attach)

    def __getattr__(self, name: str) -> Any:  # agents, score, arena, codec, ...: the env's
        return getattr(self.env, name)

    def _fresh(self) -> None:
        n = self.env.arena.n_robots
        self._current.commands = [[] for _ in range(n)]
        self._current.statuses = [[] for _ in range(n)]

    def _attach(self, arena: Arena) -> None:
        arena.frame_listeners.append(self._on_frame)
        for i, client in enumerate(arena.clients):
            client.transport = _RecordingTransport(client.transport, self, i)

    def _on_frame(self, frame: VisionFrame) -> None:
        self._current.frames.append(_frame_data(frame))

    def _begin(self, actions: dict[str, list[float]]) -> None:
        self._current = StepRecord(actions)
        self._fresh()

    def _finish(self, obs: Mapping[str, np.ndarray], rewards: Mapping[str, float]) -> None:
        rec = self._current
        rec.observations = {a: np.asarray(o).tolist() for a, o in obs.items()}
        rec.rewards = {a: float(r) for a, r in rewards.items()}
        rec.state = self.env.state().tolist()
        rec.ended = not self.env.agents
        self.recording.steps.append(rec)
        self._current = StepRecord({})
        self._fresh()

    def reset(self, seed: int | None = None, options: dict | None = None):
        """``env.reset``, recorded as step 0 of a new recording. Give a seed to replay."""
        self._begin({})
        try:
            obs, infos = self.env.reset(seed=seed, options=options)
        except Exception:
            self._begin({})
            raise
        self.recording = Recording(self.config, seed, to_data(options), [])
        self._finish(obs, {})
        return obs, infos

    def step(self, actions: Mapping[str, Any]):
        """``env.step``, recorded; a call the env refuses records nothing."""
        if self.recording is None:
            raise RuntimeError("EpisodeRecorder: call reset() before step()")
        self._begin({})
        try:
            out = self.env.step(actions)
        except Exception:
            self._begin({})
            raise
        # Taken, so six real numbers each: kept as the float64 values the env used.
        self._current.actions = {a: [float(v) for v in np.asarray(x, dtype=np.float64)]
                                 for a, x in actions.items()}
        self._finish(out[0], out[1])
        return out


# --- replay ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Divergence:
    step: int  # 0 is the reset
    what: str  # "commands", "statuses", "frames", "observations", "rewards", "state", "ended"
    detail: str


@dataclass(frozen=True)
class ReplayResult:
    steps: int  # steps compared (the reset included)
    divergence: Divergence | None

    @property
    def ok(self) -> bool:
        return self.divergence is None


def _first_difference(name: str, want: Any, got: Any) -> str | None:
    if want == got:
        return None
    if isinstance(want, Mapping) and isinstance(got, Mapping):
        for key in sorted(set(want) | set(got)):
            d = _first_difference(f"{name}[{key!r}]", want.get(key), got.get(key))
            if d is not None:
                return d
    if isinstance(want, list) and isinstance(got, list):
        for k, (w, g) in enumerate(zip(want, got, strict=False)):
            d = _first_difference(f"{name}[{k}]", w, g)
            if d is not None:
                return d
        if len(want) != len(got):
            return f"{name}: recorded {len(want)} items, replayed {len(got)}"
    return f"{name}: recorded {want!r}, replayed {got!r}"


def replay(recording: Recording | str | Path) -> ReplayResult:
    """Rebuild the env from ``recording``, play its actions, and compare every step."""
    if not isinstance(recording, Recording):
        recording = Recording.load(recording)
    env = UbotSoccer2v2(**from_data(recording.config))
    recorder = EpisodeRecorder(env)
    recorder.reset(seed=recording.seed, options=from_data(recording.options))
    for k, want in enumerate(recording.steps):
        if k:
            if not env.agents:
                return ReplayResult(k, Divergence(k, "ended", "the replayed episode ended "
                                                  "before the recording did"))
            recorder.step({a: np.asarray(v, dtype=np.float64) for a, v in want.actions.items()})
        got = recorder.recording.steps[k]
        # Causes first: a changed action shows in this step's commands before the robot
        # has moved enough for a frame or a status packet to tell.
        for what in ("commands", "statuses", "frames", "observations", "rewards", "state",
                     "ended"):
            detail = _first_difference(what, getattr(want, what), getattr(got, what))
            if detail is not None:
                return ReplayResult(k + 1, Divergence(k, what, detail))
    return ReplayResult(len(recording.steps), None)


__all__ = ["Divergence", "EpisodeRecorder", "Recording", "ReplayResult", "StepRecord",
           "env_config", "from_data", "replay", "to_data"]
