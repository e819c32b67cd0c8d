"""Running a command-line tool as a user would: a subprocess, in a scratch folder.

The ``tool`` fixture (conftest.py) runs one, :func:`run_batch` a table of bad invocations a
few at a time. ``tool("ubot_cli.play", "--ppm", "0")`` runs ``python -m ubot_cli.play --ppm
0`` with the scratch folder as its working directory (so default outputs such as ``out/``
land there) and returns a :class:`ToolRun`; :func:`assert_usage_error` checks the contract
of ``ubot_cli/cli.py``: exit 2, one line ``error: …`` naming what was wrong, no traceback,
quickly (before any work), and nothing written.
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FAIL_WITHIN_S = 20.0  # s; an import of the tool plus its checks, on a loaded 2-core machine


def ctrl_c_reaches_it() -> None:
    """``preexec_fn`` for a tool a test will Ctrl-C: SIGINT as at a terminal. A job started
    in the background by a non-interactive shell (as a CI runner may start the suite)
    inherits SIGINT ignored, and Python then never raises KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)



@dataclass
class ToolRun:
    args: tuple[str, ...]
    returncode: int
    stdout: str
    stderr: str
    seconds: float
    cwd: Path

    @property
    def stderr_lines(self) -> list[str]:
        return [line for line in self.stderr.splitlines() if line.strip()]


def snapshot(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` and a digest of its bytes."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def run_tool(module: str, *args: str, cwd: Path, timeout: float = 120.0,
             env: dict[str, str] | None = None, stdin: str | None = None) -> ToolRun:
    """``python -m MODULE ARGS`` with ``cwd`` as the working directory."""
    environment = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg",
                   "SDL_VIDEODRIVER": "dummy", **(env or {})}
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, env=environment,
                          capture_output=True, text=True, timeout=timeout, input=stdin)
    return ToolRun((module, *args), done.returncode, done.stdout, done.stderr,
                   time.monotonic() - start, Path(cwd))


def assert_usage_error(run: ToolRun, *words: str, before: dict[str, str] | None = None) -> None:
    """Exit 2, one line on stderr starting ``error:`` that contains every one of ``words``
    (an option's name, the bad value), no traceback, within FAIL_WITHIN_S, and (``before``,
    a :func:`snapshot` taken before the run) nothing under the run's folder written or
    changed."""
    where = f"{' '.join(run.args)} ->\n{run.stderr}"
    assert run.returncode == 2, where
    assert "Traceback" not in run.stderr, where
    lines = run.stderr_lines
    assert len(lines) == 1 and lines[0].startswith("error: "), where
    for word in words:
        assert word in lines[0], f"{word!r} not named: {where}"
    assert run.seconds < FAIL_WITHIN_S, f"took {run.seconds:.1f} s to fail: {where}"
    if before is not None:
        assert snapshot(run.cwd) == before, f"files were written or changed: {where}"


# Many bad invocations of one tool at once (run_batch): each in its own scratch folder, a
# few at a time, since each is a subprocess that mostly imports; each run's own time to
# fail is still checked.
BATCH_WORKERS = 3  # subprocesses at once; each one's own time to fail is still checked


def run_batch(module: str | Sequence[str], table: Sequence[Sequence[str]], folders: Path,
              prepare: Callable[[Path], None]) -> list[tuple[ToolRun, dict[str, str]]]:
    """Run ``module`` (or ``module[i]`` for the i-th row) once per argument list in ``table``,
    each in a fresh folder under ``folders`` set up by ``prepare``; each run with the snapshot
    of its folder before it."""
    environment = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg",
                   "SDL_VIDEODRIVER": "dummy"}
    modules = [module] * len(table) if isinstance(module, str) else list(module)

    def one(index: int) -> tuple[ToolRun, dict[str, str]]:
        cwd = folders / f"run{index}"
        cwd.mkdir(parents=True)
        prepare(cwd)
        before = snapshot(cwd)
        start = time.monotonic()
        done = subprocess.run([sys.executable, "-m", modules[index], *table[index]], cwd=cwd,
                              env=environment, capture_output=True, text=True, timeout=120)
        return (ToolRun((modules[index], *table[index]), done.returncode, done.stdout,
                        done.stderr, time.monotonic() - start, cwd), before)

    with ThreadPoolExecutor(BATCH_WORKERS) as pool:
        return list(pool.map(one, range(len(table))))
