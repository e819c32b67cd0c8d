"""The base of the team server's small value records (``teamserver.observation``'s
``ObservedRobot``, ``TeamObservation`` and ``TeamCommand``, ``teamserver.vision``'s
``VisionFrame``): frozen dataclasses in all but how they are built."""

from __future__ import annotations

import dataclasses
import types
from typing import Any, cast


class Record:
    """The base of small value records (module docstring): dataclasses, equal and hashed
    by their fields as frozen ones are, their fields ``Final``, but built by a written-out
    ``__init__`` (``@dataclass(init=False, unsafe_hash=True)`` on the subclass). A frozen
    dataclass's generated ``__init__`` sets every field through ``object.__setattr__``:
    about 1.6 µs an object, compiled or not, against 0.05 µs for these compiled (whose
    ``Final`` fields the compiled class makes read-only), and a scripted team's decisions
    build about twenty a match step. As plain Python (no compiled build) a field can be set
    once, in ``__init__``, and never again. ``dataclasses.replace``, ``fields`` and
    ``asdict`` work on them as on any dataclass; pickles and copies are built by the
    constructor, from the fields."""

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        fields = dataclasses.fields(cast(Any, self))  # each subclass is a dataclass
        return type(self), tuple(getattr(self, f.name) for f in fields)


def _set_once(record: Any, name: str, value: Any) -> None:
    """A plain-Python record's ``__setattr__``: each field once (its ``__init__``)."""
    if name in record.__dict__:
        raise AttributeError(f"cannot assign to field {name!r}: {type(record).__name__} "
                             f"is immutable")
    object.__setattr__(record, name, value)


# Plain Python, not compiled: fields are set once. (getattr/setattr: the type checker that
# compiles this module refuses a method read or assigned through the class.)
if isinstance(getattr(Record, "__reduce__"), types.FunctionType):  # noqa: B009
    setattr(Record, "__setattr__", _set_once)  # noqa: B010
