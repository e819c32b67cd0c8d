"""Many arenas in one process, in lockstep: a prototype of what batching matches gives.

VMAS and other batched simulators step thousands of environments in one call, and their
aggregate speed on one core grows with the batch. Here each match is four firmwares, their
links and clients, a vision server and a plant, and only the plant is the same arithmetic
for every match. ``LockstepArenas`` steps N arenas one substep at a time: each arena's work
around its plant (``Arena.substep_io``), then all N plants in one compiled call
(``drivetrain.run_substeps_many``) instead of N calls through ``World.step``. Every arena
goes exactly as it would alone, bit for bit (the tests check it).

``ubot_cli.bench_lockstep`` measures the aggregate real-time factor of N matches stepped
one after another, in lockstep, and with the plant taken out altogether (the bound on any
batching of the physics); docs/performance.md has the figures.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ubot_env import drivetrain
from ubot_env.arena import Arena


class LockstepArenas:
    """N arenas whose plants step together. ``step(substeps)`` advances every arena by
    ``substeps`` substeps; each arena is used as usual in between (its clients take targets,
    it is reset, its state is read).

    Args:
        arenas: the arenas, at the same substep length (they need not be at the same time).
    """

    def __init__(self, arenas: Sequence[Arena]) -> None:
        if not arenas:
            raise ValueError("LockstepArenas: need at least one arena")
        steps = {arena.world.params.timing.substep_ms for arena in arenas}
        if len(steps) != 1:
            raise ValueError(f"LockstepArenas: the arenas' substeps differ ({sorted(steps)} ms)")
        self.arenas = list(arenas)
        self.worlds = [arena.world for arena in self.arenas]
        self._each: list[tuple] = []  # each world's native_rows when _rows were stacked
        self._rows: tuple[np.ndarray, np.ndarray] | None = None
        self.batched_substeps = 0  # substeps whose plants ran in the one call
        self.single_substeps = 0  # world-substeps that took World.step (not quiet)

    def _batch(self) -> tuple[np.ndarray, np.ndarray] | None:
        """run_substeps_many's rows for this substep: every world's ``native_rows``, stacked
        again when one of them changed; None when a world must take its Python path."""
        each = []
        for world in self.worlds:
            rows = world.native_rows()
            if rows is None:
                return None
            each.append(rows)
        if len(each) != len(self._each) or any(
                a is not b for a, b in zip(each, self._each, strict=True)):
            self._each = each
            self._rows = (np.concatenate([rows[0] for rows in each]),
                          np.concatenate([rows[1] for rows in each]))
        return self._rows

    def step(self, substeps: int = 1) -> None:
        arenas, worlds = self.arenas, self.worlds
        for _ in range(substeps):
            for arena in arenas:
                arena.substep_io()
            rows = self._batch()
            if rows is None:
                for world in worlds:
                    world.step(1)
                self.single_substeps += len(worlds)
                continue
            drivetrain.run_substeps_many(1, *rows)
            for world in worlds:
                world.stepped(1)
            self.batched_substeps += 1
