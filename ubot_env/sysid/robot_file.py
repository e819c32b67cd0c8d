"""A robot file (``robot.json``): one U-bot's plant, as calibration found it, for every tool.

    {"format": "ubot-robot", "version": 1,
     "robot": {"mass": 2.6, "inertia": 0.0179, ...,
               "motor": {"resistance": 2.2, "ke": 0.0109, ...},
               "wheel": {...}, "battery": {...}, "driver": {...},
               "build": {"wheels": [{"radius": 2.1e-05, "motor_constant": 0.013, ...}, x3],
                         "com_offset": [0.0029, -0.0006]}},
     "fit": {"back_emf_1": {"value": 0.2015, "ci95": 0.0002, "unit": "V·s/rad"}, ...},
     "measured": {"link_latency": 0.023, "vision_latency": 0.037},
     "source": {"experiment_id": "...", "log": "...", ...}}

``robot`` holds every plant parameter of :class:`~ubot_env.params.RobotParams` that the
drives, wheels, battery and bridges use (SI units, the dataclasses' own names), and the
robot's deviations from its design (``build``: per wheel, as ``ubot_env.manufacturing``
defines them). It describes one robot as built, so it carries no manufacturing spread:
:func:`robot_from_dict` gives ``tolerances = none`` and an Arena builds it exactly. Kicker
and dribbler are the design's (the calibration does not touch them). ``fit`` and
``measured`` are what the calibration found, for people; the plant is ``robot``.

Reading checks the format and version, refuses a field that is not a parameter (naming it
and the valid ones), a value of the wrong type, and any impossible value (the dataclasses'
own checks, naming the field).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import fields, is_dataclass, replace
from pathlib import Path
from typing import Any

from controllers.param_checks import ParameterError
from ubot_env.manufacturing import ManufacturingTolerances, RobotBuild, WheelBuild
from ubot_env.params import BatteryParams, DriverParams, MotorParams, RobotParams, WheelParams

FORMAT = "ubot-robot"
VERSION = 1
# The parts of RobotParams a robot file carries (the plant), and their classes.
SECTIONS = {"motor": MotorParams, "wheel": WheelParams, "battery": BatteryParams,
            "driver": DriverParams}
TOP_LEVEL = ("radius", "front_offset", "mass", "inertia", "wheel_base", "mouth_width",
             "ball_sensor_range", "elasticity", "friction")


class RobotFileError(ParameterError):
    """A robot file that cannot be used; the message names the file and the field."""


def _plain(obj: Any) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name) for f in fields(obj)}


def robot_to_dict(robot: RobotParams, fit: dict | None = None, measured: dict | None = None,
                  source: dict | None = None) -> dict:
    """The robot file's content for ``robot`` (its design values and its build)."""
    body: dict[str, Any] = {name: getattr(robot, name) for name in TOP_LEVEL}
    for name in SECTIONS:
        body[name] = _plain(getattr(robot, name))
    body["build"] = {"wheels": [_plain(w) for w in robot.build.wheels],
                     "com_offset": list(robot.build.com_offset)}
    out: dict[str, Any] = {"format": FORMAT, "version": VERSION, "robot": body}
    if fit is not None:
        out["fit"] = fit
    if measured is not None:
        out["measured"] = measured
    if source is not None:
        out["source"] = source
    return out


def robot_file_text(robot: RobotParams, **extra: Any) -> str:
    return json.dumps(robot_to_dict(robot, **extra), indent=2, ensure_ascii=False) + "\n"


def _number(where: str, value: Any, integer: bool = False) -> float | int:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RobotFileError(f"{where} must be a number (got {value!r})")
    if integer:
        if not isinstance(value, int) and not float(value).is_integer():
            raise RobotFileError(f"{where} must be a whole number (got {value!r})")
        return int(value)
    if not math.isfinite(value):
        raise RobotFileError(f"{where} must be finite (got {value!r})")
    return float(value)


def _section(where: str, data: Any, cls: type, base: Any) -> Any:
    if not isinstance(data, dict):
        raise RobotFileError(f"{where} must be an object (got {type(data).__name__})")
    valid = {f.name: f for f in fields(cls)}
    changes = {}
    for key, value in data.items():
        if key not in valid:
            raise RobotFileError(f"{where}.{key} is not a parameter; valid: "
                                 f"{', '.join(sorted(valid))}")
        current = getattr(base, key)
        if isinstance(current, str):
            if not isinstance(value, str):
                raise RobotFileError(f"{where}.{key} must be text (got {value!r})")
            changes[key] = value
        elif is_dataclass(current):
            raise RobotFileError(f"{where}.{key} cannot be set in a robot file")
        else:
            changes[key] = _number(f"{where}.{key}", value, isinstance(current, int)
                                   and not isinstance(current, bool))
    try:
        return replace(base, **changes)
    except ParameterError as error:
        raise RobotFileError(f"{where}: {error}") from None


def robot_from_dict(data: Any, where: str = "robot file") -> RobotParams:
    """The robot a robot file's content describes; raises :class:`RobotFileError`."""
    if not isinstance(data, dict):
        raise RobotFileError(f"{where}: not a JSON object")
    if data.get("format") != FORMAT:
        raise RobotFileError(f"{where}: format is {data.get('format')!r}, expected {FORMAT!r}")
    if data.get("version") != VERSION:
        raise RobotFileError(f"{where}: version {data.get('version')!r}; this code reads "
                             f"version {VERSION}")
    unknown = set(data) - {"format", "version", "robot", "fit", "measured", "source"}
    if unknown:
        raise RobotFileError(f"{where}: unknown key {sorted(unknown)[0]!r}")
    body = data.get("robot")
    if not isinstance(body, dict):
        raise RobotFileError(f"{where}: 'robot' must be an object of plant parameters")
    design = RobotParams()
    top = {}
    parts: dict[str, Any] = {}
    for key, value in body.items():
        if key in SECTIONS:
            parts[key] = _section(f"robot.{key}", value, SECTIONS[key], getattr(design, key))
        elif key == "build":
            parts[key] = _build(value)
        elif key in TOP_LEVEL:
            top[key] = _number(f"robot.{key}", value)
        else:
            raise RobotFileError(f"robot.{key} is not a parameter; valid: "
                                 f"{', '.join(sorted((*TOP_LEVEL, *SECTIONS, 'build')))}")
    try:
        return replace(design, **top, **parts, tolerances=ManufacturingTolerances.none())
    except ParameterError as error:
        raise RobotFileError(f"{where}: {error}") from None


def _build(data: Any) -> RobotBuild:
    if not isinstance(data, dict):
        raise RobotFileError("robot.build must be an object")
    unknown = set(data) - {"wheels", "com_offset"}
    if unknown:
        raise RobotFileError(f"robot.build.{sorted(unknown)[0]} is not a parameter; valid: "
                             "com_offset, wheels")
    wheels = data.get("wheels", [{}, {}, {}])
    if not isinstance(wheels, list) or len(wheels) != 3:
        raise RobotFileError("robot.build.wheels must be a list of 3 wheels")
    built = tuple(_section(f"robot.build.wheels[{k}]", w, WheelBuild, WheelBuild())
                  for k, w in enumerate(wheels))
    com = data.get("com_offset", [0.0, 0.0])
    if not isinstance(com, list) or len(com) != 2:
        raise RobotFileError("robot.build.com_offset must be [x, y] in m")
    offset = (_number("robot.build.com_offset[0]", com[0]),
              _number("robot.build.com_offset[1]", com[1]))
    try:
        return RobotBuild(wheels=built, com_offset=offset)  # type: ignore[arg-type]
    except ParameterError as error:
        raise RobotFileError(f"robot.build: {error}") from None


def read_robot_file(path: str | Path) -> RobotParams:
    """Load ``robot.json``; every error names the file and what is wrong."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise RobotFileError(f"{path}: cannot read it ({error.strerror or error})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise RobotFileError(f"{path}: not JSON ({error})") from None
    try:
        return robot_from_dict(data, str(path))
    except RobotFileError as error:
        message = str(error)
        raise RobotFileError(message if message.startswith(str(path))
                             else f"{path}: {message}") from None


RobotSpec = RobotParams | str | os.PathLike  # a robot, or the path of its robot file


def robot_of(spec: RobotSpec) -> RobotParams:
    """``spec`` as a robot: a ``RobotParams`` as it is, a path read as a robot file."""
    if isinstance(spec, RobotParams):
        return spec
    if isinstance(spec, str | os.PathLike):
        return read_robot_file(spec)
    raise ParameterError(f"a robot is a RobotParams or the path of a robot file (got "
                         f"{type(spec).__name__})")


def robots_of(spec: RobotSpec | Any, count: int) -> list[RobotParams]:
    """``count`` robots: one spec (a robot or a robot file) for all, or a sequence of
    ``count`` specs."""
    if isinstance(spec, RobotParams | str | os.PathLike):
        return [robot_of(spec)] * count
    specs = list(spec)
    if len(specs) != count:
        raise ParameterError(f"robots: need {count} (RobotParams or robot files), got "
                             f"{len(specs)}")
    return [robot_of(s) for s in specs]
