"""A cooperative, time-triggered task scheduler (Sec. 3, "Overall System Integration").

The task table is data: each task runs every ``period_ticks`` ticks, ``offset_ticks`` into
its period, counted from the scheduler's first tick (each robot boots at its own time, so
phase is per instance). Tasks due on the same tick run in table order, each to completion.
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Final

from mypy_extensions import mypyc_attr

_UINT32: Final = 0xFFFFFFFF  # Final: compiled, a constant in the code
# _due_ms before the first tick: no uint32 HAL time. An int, not None: compiled, an
# ``int | None`` attribute is a boxed object, and each tick would allocate its next one.
_NOT_STARTED: Final = -1


@mypyc_attr(serializable=True)  # pickles without calling __init__
@dataclass(frozen=True, slots=True)
class Task:
    """One row of the task table."""

    name: str
    period_ticks: int
    offset_ticks: int
    run: Callable[[], None]

    def __post_init__(self) -> None:
        if self.period_ticks < 1:
            raise ValueError(f"task {self.name}: period_ticks must be >= 1, got "
                             f"{self.period_ticks}")
        if not 0 <= self.offset_ticks < self.period_ticks:
            raise ValueError(f"task {self.name}: offset_ticks must lie in "
                             f"0..{self.period_ticks - 1}, got {self.offset_ticks}")


@mypyc_attr(serializable=True)  # pickles without calling __init__
class Scheduler:
    """Runs the tasks due at each tick of a millisecond clock.

    ``tick(now_ms)`` is called at least once per tick; a call before the next tick is due
    does nothing. A call that finds one or more whole ticks already past is an overrun: it
    is counted, the missed ticks' tasks are skipped (never run in a burst), and the tick now
    due runs, so the schedule keeps its phase.
    """

    __slots__ = (
        "_tasks",
        "_tick_ms",
        "_slots",
        "_frame",
        "_due_ms",
        "now_ms",
        "ticks",
        "overruns",
        "missed_ticks",
    )

    def __init__(self, tasks: Sequence[Task], tick_ms: int) -> None:
        if tick_ms < 1:
            raise ValueError(f"tick_ms must be >= 1, got {tick_ms}")
        self._tasks = tuple(tasks)
        self._tick_ms = tick_ms
        # Precomputed: the tasks of each tick of the hyperperiod, in table order.
        self._frame = math.lcm(*(task.period_ticks for task in self._tasks)) if tasks else 1
        self._slots = tuple(
            tuple(task.run for task in self._tasks
                  if k % task.period_ticks == task.offset_ticks)
            for k in range(self._frame)
        )
        self._due_ms = _NOT_STARTED  # HAL time of the next tick (uint32), or _NOT_STARTED
        # The running tick's slot on the schedule, in ms since the first tick (unbounded):
        # the firmware's own clock. A late tick still reads its slot's time.
        self.now_ms = 0
        self.ticks = 0  # ticks since the first, missed ones included
        self.overruns = 0  # calls that found whole ticks already past
        self.missed_ticks = 0  # ticks whose tasks were skipped by those overruns

    @property
    def tasks(self) -> tuple[Task, ...]:
        return self._tasks

    @property
    def next_ms(self) -> int:
        """The slot time of the next tick to run, on the firmware's own clock."""
        return 0 if self._due_ms == _NOT_STARTED else self.now_ms + self._tick_ms

    def tick(self, hal_ms: int) -> bool:
        """Run the tasks due at HAL time hal_ms (uint32, may wrap); True if a tick ran."""
        due = self._due_ms
        if hal_ms == due:  # the usual call, right on time: the general path below, shortened
            tick_ms = self._tick_ms
            self._due_ms = (due + tick_ms) & _UINT32
            ticks = self.ticks = self.ticks + 1
            self.now_ms = ticks * tick_ms
            for run in self._slots[ticks % self._frame]:
                run()
            return True
        if due == _NOT_STARTED:
            self._due_ms = (hal_ms + self._tick_ms) & _UINT32
            for run in self._slots[0]:
                run()
            return True
        # The uint32 difference read as int32: the MCU's wrap-safe "how far past".
        late = ((hal_ms - due + 0x80000000) & _UINT32) - 0x80000000
        if late < 0:
            return False
        tick_ms = self._tick_ms
        advance = 1
        if late >= tick_ms:
            skipped = late // tick_ms
            self.overruns += 1
            self.missed_ticks += skipped
            advance += skipped
        self._due_ms = (due + advance * tick_ms) & _UINT32
        ticks = self.ticks = self.ticks + advance
        self.now_ms = ticks * tick_ms
        for run in self._slots[ticks % self._frame]:
            run()
        return True
