"""Validation and override helpers shared by every parameter dataclass.

Parameters are frozen dataclasses in SI units (the firmware's, the world's). A bad
value fails at construction with a :class:`ParameterError` that names the
class and the field, and overrides go through :func:`override`, which refuses
names that do not exist instead of silently ignoring them.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, TypeVar

T = TypeVar("T")


class ParameterError(ValueError):
    """A configuration value is impossible; the message names the field."""


def _fail(obj: object, name: str, why: str) -> None:
    value = getattr(obj, name)
    raise ParameterError(f"{type(obj).__name__}.{name} {why} (got {value!r})")


def require_finite(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not isinstance(value, int | float) or not math.isfinite(value):
            _fail(obj, name, "must be a finite number")


def require_positive(obj: object, *names: str) -> None:
    require_finite(obj, *names)
    for name in names:
        if getattr(obj, name) <= 0:
            _fail(obj, name, "must be > 0")


def require_non_negative(obj: object, *names: str) -> None:
    require_finite(obj, *names)
    for name in names:
        if getattr(obj, name) < 0:
            _fail(obj, name, "must be >= 0")


def require_range(obj: object, name: str, low: float, high: float) -> None:
    require_finite(obj, name)
    if not low <= getattr(obj, name) <= high:
        _fail(obj, name, f"must lie in [{low}, {high}]")


def require_int(obj: object, name: str, low: int, high: int | None = None) -> None:
    value = getattr(obj, name)
    if not isinstance(value, int) or isinstance(value, bool):
        _fail(obj, name, "must be an integer")
    if value < low or (high is not None and value > high):
        _fail(obj, name, f"must lie in [{low}, {high if high is not None else 'inf'}]")


def require(obj: object, name: str, ok: bool, why: str) -> None:
    if not ok:
        _fail(obj, name, why)


def override(params: T, **changes: Any) -> T:
    """Return a copy of ``params`` with fields replaced, nested ones by dotted path.

    ``override(robot, mass=3.0, **{"motor.resistance": 2.5})`` changes the
    robot's mass and its motor's resistance; an unknown name raises
    :class:`ParameterError` listing the valid ones.
    """
    direct: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    valid = {f.name for f in dataclasses.fields(params)}  # type: ignore[arg-type]
    for key, value in changes.items():
        head, _, rest = key.partition(".")
        if head not in valid:
            raise ParameterError(
                f"{type(params).__name__} has no field {head!r}; valid: {', '.join(sorted(valid))}"
            )
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            direct[head] = value
    for head, sub in nested.items():
        direct[head] = override(direct.get(head, getattr(params, head)), **sub)
    return dataclasses.replace(params, **direct)  # type: ignore[type-var]
