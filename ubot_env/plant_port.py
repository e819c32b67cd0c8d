"""A world's arrays as its robots' hardware reads and writes them, in compiled code.

The firmware sets its motor and dribbler duties and reads its encoders and ball sensor
once a period through the HAL (``ubot_env.sim_hal``), four robots at a time: a few
numbers each, where an interpreted call into ``World`` cost more than the work. A
``PlantPort`` holds item views of the world's arrays and does that work; ``World``'s own
accessors call it too, so each rule is written once. mypyc compiles this module
(``ubot_compiled.build``).
"""

from __future__ import annotations

import math
from typing import Any, Final

import numpy as np
from mypy_extensions import mypyc_attr

_INF: Final = math.inf


def _flat(array: np.ndarray) -> Any:
    """A one-dimensional memoryview of a C-contiguous array's items, row after row (an
    item index is far cheaper than a tuple index). Any: typeshed's memoryview holds ints."""
    if not array.flags.c_contiguous:
        raise ValueError("PlantPort: the world's arrays must be C-contiguous")
    cells: Any = memoryview(array.reshape(-1))  # type: ignore[arg-type]  # a view, not a copy
    return cells


class PlantPort:
    """Item views of a world's ``duties`` (n, 3), ``dribbler`` (n,), encoder counts (n, 3)
    and ball sensors (n,: 1.0 sees the ball): the arrays themselves, not copies."""

    __slots__ = ("_duty_cells", "_dribbler_cells", "_encoder_cells", "_sensed_cells")

    def __init__(self, duties: np.ndarray, dribbler: np.ndarray, encoders: np.ndarray,
                 sensed: np.ndarray) -> None:
        self._duty_cells = _flat(duties)
        self._dribbler_cells = _flat(dribbler)
        self._encoder_cells = _flat(encoders)
        self._sensed_cells = _flat(sensed)

    def set_duties(self, robot: int, d1: float, d2: float, d3: float) -> None:
        """Set a robot's three motor duties (clipped to [−1, 1] by the drive)."""
        if not (-_INF < d1 < _INF and -_INF < d2 < _INF and -_INF < d3 < _INF):
            raise ValueError(f"robot {robot}: motor duties must be finite (got {d1}, {d2}, {d3})")
        cells = self._duty_cells
        k = 3 * robot
        cells[k] = d1
        cells[k + 1] = d2
        cells[k + 2] = d3

    def set_dribbler(self, robot: int, duty: float) -> None:
        """Set a robot's dribbler duty (clipped to [0, 1] by the drive)."""
        if not -_INF < duty < _INF:
            raise ValueError(f"robot {robot}: dribbler duty must be finite (got {duty})")
        self._dribbler_cells[robot] = duty

    def encoder_counts(self, robot: int) -> tuple[int, int, int]:
        """Integer quadrature counts per wheel since start (unbounded; a HAL wraps them)."""
        e = self._encoder_cells
        k = 3 * robot
        return e[k], e[k + 1], e[k + 2]

    def ball_sensor(self, robot: int) -> bool:
        """Whether the break-beam in the mouth sees the ball (as last read out)."""
        return self._sensed_cells[robot] != 0.0

    def ball_sensors(self) -> list[float]:
        """Every robot's :meth:`ball_sensor` as 1.0 or 0.0, in one call (the env reads them
        all at every tick)."""
        return [1.0 if seen != 0.0 else 0.0 for seen in self._sensed_cells]


@mypyc_attr(serializable=True)  # pickles without calling __init__
class PlantClock:
    """A world's clock (ms since its start, whole substeps), as compiled code reads it:
    every robot's HAL and link end reads it at every tick. ``World`` keeps it current; the
    world and the readers share one object (a pickle or deep copy of them together, too)."""

    __slots__ = ("time_ms", "substeps", "substep_ms")

    def __init__(self, substep_ms: int = 2) -> None:
        self.time_ms = 0
        self.substeps = 0  # substeps since the world's start
        self.substep_ms = substep_ms

    def stepped(self, substeps: int) -> None:
        """Count ``substeps`` more substeps (``time_ms`` stays whole substeps)."""
        self.substeps += substeps
        self.time_ms = self.substeps * self.substep_ms


@mypyc_attr(serializable=True)  # pickles without calling __init__ (World rebuilds it)
class QuietSpace:
    """Whether ``cpSpaceStep`` alone now does all that pymunk's ``Space.step`` would do in
    ``space`` (a ``pymunk.Space``): pending adds and removes (only made inside collision
    callbacks), post-step callbacks, a mass check of newly added bodies, letting go of
    removed shapes (collision handlers count: their callbacks may queue such work), and
    the threaded solver. Call it. It holds the space's own containers of that work, which
    pymunk fills and clears in place (a copied space is a new space: ``World`` makes a new
    check for it), so a check reads no attribute by name but ``threaded``."""

    __slots__ = ("_space", "_handlers", "_callbacks", "_to_check", "_removed")

    def __init__(self, space: Any) -> None:
        self._space = space
        self._handlers: dict[Any, Any] = space._handlers
        self._callbacks: dict[Any, Any] = space._post_step_callbacks
        self._to_check: set[Any] = space._bodies_to_check
        self._removed: dict[Any, Any] = space._removed_shapes

    def __call__(self) -> bool:
        return not (self._handlers or self._callbacks or self._to_check or self._removed
                    or self._space.threaded)


@mypyc_attr(serializable=True)  # pickles without calling __init__ (World rebuilds it)
class NativeSteps:
    """``World.step``'s compiled path, which the arena calls at every substep without
    ``World``'s interpreted frame: ``n`` substeps of the plant in one call of
    ``drivetrain.run_substeps_many`` on the world's row, then the clock, when the space
    is quiet (``QuietSpace``) and the world has made its row (``World.native_rows``).
    Otherwise :meth:`step` does nothing and says so, and ``World.step`` takes its own
    path. One object per world's buffers; ``World`` seats and forgets the row."""

    __slots__ = ("_run", "_quiet", "_clock", "_rows", "_floats")

    def __init__(self, run: Any, quiet: QuietSpace, clock: PlantClock) -> None:
        self._run = run  # drivetrain.run_substeps_many (a numba dispatcher)
        self._quiet = quiet
        self._clock = clock
        self._rows: Any = None  # the (1, MANY_ROW) int64 row, or None until seated
        self._floats: Any = None  # its (1, 2) float row: dt, the ball's largest travel

    def seat(self, rows: Any, floats: Any) -> None:
        self._rows = rows
        self._floats = floats

    def forget(self) -> None:
        """The row points at arrays the world no longer steps: until seated again, only
        ``World.step`` steps (and makes the row afresh)."""
        self._rows = None
        self._floats = None

    def step(self, n: int) -> bool:
        """Step ``n`` substeps natively if it can (True), else nothing (False)."""
        rows = self._rows
        if rows is None or not self._quiet():
            return False
        self._run(n, rows, self._floats)
        self._clock.stepped(n)
        return True
