"""The 2v2 env beside its peers, in interleaved rounds on one core: what
``ubot_cli.bench_peers`` runs.

Every system (:mod:`ubot_env.peer_systems`) is made once and warmed up, and given a step
count that takes about ``round_s`` of wall time. Then round k runs each system once, in an
order rotated by k, so that a slow minute of a loaded machine falls on all of them alike;
each run gives a real-time factor (simulated seconds per wall second). A system is stepped
in this process, or in a worker under another interpreter (a peer's own venv), pinned to
the same core. The figures are each system's min, median and max over the rounds, and the
ratio of the 2v2 env to each: the median over rounds of that round's ratio.

A peer that cannot be made is a :class:`PeerUnavailable`, whose message says why and how
to get it; the rounds go on without it.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import platform
import statistics
import subprocess
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Protocol

from ubot_env import peer_systems

REFERENCE = "ubot"


class PeerUnavailable(Exception):
    """A system that could not be made or that failed while running; the message says why."""


class Timed(Protocol):
    step_s: float
    version: str

    def run(self, steps: int) -> float: ...

    def close(self) -> None: ...


OURS = ("ubot", "pymunk")  # an error in these is a bug here, not a peer that is missing


class InProcess:
    """A system stepped in this process. A peer's error, making or running it, is a
    :class:`PeerUnavailable`; ours is raised as it is."""

    def __init__(self, name: str, seed: int) -> None:
        self._ours = name in OURS
        try:
            system = peer_systems.MAKERS[name](seed)
        except Exception as error:
            if self._ours:
                raise
            if isinstance(error, ModuleNotFoundError):
                raise PeerUnavailable(f"{error.name} is not installed here") from None
            raise PeerUnavailable(f"could not make it: {type(error).__name__}: {error}"
                                  ) from error
        self.step_s, self.version, self._run = system.step_s, system.version, system.run

    def run(self, steps: int) -> float:
        try:
            return self._run(steps)
        except Exception as error:
            if self._ours:
                raise
            raise PeerUnavailable(f"{type(error).__name__}: {error}") from error

    def close(self) -> None:
        pass


# runpy: the file runs outside its package, so the peer's interpreter imports nothing of
# ours (ubot_env/__init__.py imports gymnasium) unless the system it makes asks for it
_WORKER = "import runpy, sys; runpy.run_path(sys.argv[1])['serve'](sys.argv[2:])"


class Worker:
    """A system stepped in a worker process under ``python``, pinned to ``core``
    (:func:`ubot_env.peer_systems.serve`)."""

    def __init__(self, python: str, name: str, seed: int, core: int | None) -> None:
        root = Path(peer_systems.__file__).resolve().parents[1]
        env = {**os.environ, "PYTHONPATH": str(root)}
        self._stderr = tempfile.TemporaryFile(mode="w+")
        try:
            self._process = subprocess.Popen(
                [python, "-c", _WORKER, peer_systems.__file__, name, str(seed),
                 "-" if core is None else str(core)],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr, env=env,
                text=True, bufsize=1)
        except OSError as error:
            self._stderr.close()
            raise PeerUnavailable(f"{python} does not run ({error.strerror})") from None
        hello = self._answer()
        if "error" in hello:
            self.close()
            raise PeerUnavailable(f"{python} could not make it: {hello['error']}")
        self.step_s, self.version = float(hello["step_s"]), str(hello["version"])
        self.cores = hello.get("cores")  # where it pinned itself

    def _answer(self) -> dict:
        line = self._process.stdout.readline()
        if not line:
            self._process.wait()
            self._stderr.seek(0)
            tail = [t for t in self._stderr.read().splitlines() if t.strip()][-1:]
            self.close()
            raise PeerUnavailable(f"its worker ended (exit {self._process.returncode})"
                                  + (f": {tail[0].strip()}" if tail else ""))
        return json.loads(line)

    def run(self, steps: int) -> float:
        try:
            self._process.stdin.write(json.dumps({"steps": steps}) + "\n")
        except BrokenPipeError:
            pass  # it ended: _answer says how
        return float(self._answer()["wall_s"])

    def close(self) -> None:
        """Its stdin closed, the worker ends by itself (killed if it has not in 10 s)."""
        with contextlib.suppress(OSError):  # a pipe to a worker that has ended
            self._process.stdin.close()
        try:
            self._process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
        self._process.stdout.close()
        self._stderr.close()


def open_system(name: str, seed: int, core: int | None, python: str | None = None) -> Timed:
    """System ``name`` made and ready: in this process, or in a worker under ``python``."""
    if python is None:
        return InProcess(name, seed)
    if not Path(python).is_file():
        raise PeerUnavailable(f"{python}: no such file")
    return Worker(python, name, seed, core)


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or what the platform says."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "Model", "Hardware") and value.strip():
                return value.strip()
    return platform.processor() or platform.machine() or "unknown"


def default_core() -> int | None:
    """The last core this process may run on (the first often takes the interrupts), or
    None where the OS does not pin."""
    if not hasattr(os, "sched_getaffinity"):
        return None
    return max(os.sched_getaffinity(0))


@contextlib.contextmanager
def pinned(core: int | None) -> Iterator[None]:
    """This process on ``core`` while inside, as it was after."""
    if core is None or not hasattr(os, "sched_setaffinity"):
        yield
        return
    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {core})
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)


WARMUP_STEPS = 10


def steps_for(system: Timed, round_s: float) -> int:
    """Steps that take about ``round_s`` of wall time, after a warm-up: the count grows
    fourfold until one run lasts a tenth of ``round_s`` (or 0.25 s), and its rate sets it."""
    system.run(WARMUP_STEPS)
    steps = WARMUP_STEPS
    while True:
        wall = system.run(steps)
        if wall >= min(0.1 * round_s, 0.25) or steps >= 10**7:
            break
        steps *= 4
    return max(WARMUP_STEPS, math.ceil(steps / max(wall, 1e-9) * round_s))


def rotation(names: Sequence[str], k: int) -> list[str]:
    """Round ``k``'s order: the names rotated left by k."""
    i = k % len(names) if names else 0
    return [*names[i:], *names[:i]]


def rounds_of(systems: dict[str, Timed], steps: dict[str, int], rounds: int
              ) -> tuple[dict[str, list[float | None]], dict[str, str]]:
    """Real-time factors per system and round (None where a system failed, from then on),
    and the message of each system that failed."""
    factors: dict[str, list[float | None]] = {name: [] for name in systems}
    failed: dict[str, str] = {}
    for k in range(rounds):
        for name in rotation(list(systems), k):
            if name in failed:
                factors[name].append(None)
                continue
            system = systems[name]
            try:
                wall = system.run(steps[name])
            except PeerUnavailable as error:
                failed[name] = f"failed in round {k + 1}: {error}"
                factors[name].append(None)
                continue
            factors[name].append(steps[name] * system.step_s / wall)
    return factors, failed


def summary(factors: dict[str, list[float | None]], reference: str = REFERENCE
            ) -> dict[str, dict]:
    """Per system: min, median and max real-time factor over its rounds, and
    ``ratio_of_reference``: the median, over the rounds both ran, of the reference's factor
    divided by this system's in the same round."""
    rows: dict[str, dict] = {}
    ours = factors.get(reference)
    for name, values in factors.items():
        measured = [v for v in values if v is not None]
        if not measured:
            continue
        row = {"rtf_min": min(measured), "rtf_median": statistics.median(measured),
               "rtf_max": max(measured), "rtf_rounds": values}
        if ours is not None:
            ratios = [a / b for a, b in zip(ours, values, strict=True)
                      if a is not None and b is not None]
            if ratios:
                row["ratio_of_reference"] = statistics.median(ratios)
        rows[name] = row
    return rows
