"""Instructions per env step, counted by valgrind: a speed figure that a busy machine does not move.

Wall-clock timings on a shared 2-core machine wander by more than most speed-ups (see
docs/performance.md: the same code between 867 and 1,780 decisions/s). The number of
instructions the CPU retires for a step does not: valgrind's callgrind counts them exactly,
whatever else runs beside it. Fewer instructions is not always less time (cache misses,
branch mispredictions and the FPU's latency are not counted), but for this env, whose cost
is spread over many small Python and mypyc calls, the two follow each other closely, and
instruction counts resolve a 1 % change where timings cannot resolve 20 %.

:func:`instructions_per_step` runs a workload of this checkout (or another: a checkout with
its own ``.venv``, to compare two versions of the code) twice under callgrind, once with no
steps and once with ``steps`` steps, both after the same set-up, and returns the difference
divided by ``steps``: the imports, the build and the warm-up fall out. The workload is a
short program on the env's public API alone, so an older checkout runs it too.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

# What the workloads play: name -> (what it is, the opponent of the random blue team).
# "training" is what the pure recipe's training matches ask of a match process: blue's
# actions (here drawn at random) as targets relative to each robot (reach 1.5 m, as
# agents/configs/pure_ppo.toml), the scripted baseline as yellow; "random" is the peers'
# benchmark: both teams random, absolute targets.
WORKLOADS = {
    "training": "blue random relative targets (the pure recipe's), yellow the baseline",
    "random": "both teams random actions (the peers' benchmark)",
}

_PROGRAM = """
import sys
import numpy as np
from ubot_env.referee import MatchRules
from ubot_env.soccer import UbotSoccer2v2
workload, steps = sys.argv[1], int(sys.argv[2])
training = workload == "training"
options = dict(relative_targets=True, relative_reach=1.5) if training else {}
env = UbotSoccer2v2(rules=MatchRules(duration_s=3600.0), vision="ssl", **options)
obs, _ = env.reset(seed=1)
yellow = None
if training:
    from agents.baseline import BaselineTeam
    from agents.team import TeamSpec
    yellow = BaselineTeam()
    yellow.reset(TeamSpec.of(env, "yellow"), seed=1)
rng = np.random.default_rng(0)
table = [rng.uniform(-1.0, 1.0, 6).astype(np.float32) for _ in range(200)]

def step(i):
    global obs
    if yellow is None:
        actions = {agent: table[(i + 7 * k) % 200] for k, agent in enumerate(env.agents)}
    else:
        actions = {"blue_0": table[i % 200], "blue_1": table[(i + 7) % 200]}
        actions.update(yellow.act({a: obs[a] for a in ("yellow_0", "yellow_1")}))
    obs, *_ = env.step(actions)

for i in range(20):  # warm-up: every code path the steps take has run once
    step(i)
for i in range(steps):
    step(20 + i)
import ubot_compiled
print("compiled:", ubot_compiled.state().active)
"""

_COLLECTED = re.compile(r"Collected\s*:\s*(\d+)")


class InstructionCountError(RuntimeError):
    """valgrind is missing, or the workload failed under it."""


@dataclass(frozen=True)
class InstructionCount:
    checkout: Path
    workload: str
    steps: int
    per_step: float  # instructions per env step (one decision of all four robots)
    base: int  # instructions of the run with no steps (imports, set-up, warm-up)
    compiled: bool  # whether that checkout ran its mypyc build


def python_of(checkout: Path) -> Path:
    """The checkout's own interpreter (its ``.venv``), the one ``make`` set up."""
    python = checkout / ".venv" / "bin" / "python"
    if not python.is_file():
        raise InstructionCountError(f"{checkout}: no .venv/bin/python (run `make` there first)")
    return python


def parse_collected(output: str) -> int:
    """The instruction total from callgrind's summary line ("Collected : N")."""
    found = _COLLECTED.findall(output)
    if not found:
        raise InstructionCountError("callgrind printed no 'Collected' total:\n" + output[-2000:])
    return int(found[-1])


def _run(python: Path, checkout: Path, workload: str, steps: int,
         valgrind: str | None) -> subprocess.CompletedProcess:
    # One thread a BLAS and OpenMP pool: OpenBLAS's idle threads spin for a while after they
    # start, and callgrind counts their spinning too (about 27 M instructions a run, a
    # different amount in each), which is no work of the step.
    env = {**os.environ, "PYTHONHASHSEED": "0", "PYTHONPATH": str(checkout),
           "PYTHONDONTWRITEBYTECODE": "1", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    command = [str(python), "-c", _PROGRAM, workload, str(steps)]
    if valgrind is not None:
        command = [valgrind, "--tool=callgrind", "--callgrind-out-file=/dev/null", *command]
    done = subprocess.run(command, cwd=checkout, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise InstructionCountError(f"{checkout}: the {workload} workload failed "
                                    f"(exit {done.returncode}):\n{done.stderr[-2000:]}")
    return done


def instructions_per_step(checkout: Path, workload: str = "training", steps: int = 200,
                          valgrind: str | None = None) -> InstructionCount:
    """Instructions per env step of ``workload`` in ``checkout`` (see the module's docstring).

    A first run under valgrind, not counted: numba keys its cache by the CPU, and the CPU
    valgrind shows it differs from the real one, so that run compiles the plant's kernels
    for it and caches them (counted, the compile would be most of the figure). Then the
    counted runs with 0 and ``steps`` steps. About 2 minutes each for 200 steps."""
    if workload not in WORKLOADS:
        raise ValueError(f"workload must be one of {sorted(WORKLOADS)} (got {workload!r})")
    if steps < 1:
        raise ValueError(f"steps must be >= 1 (got {steps})")
    tool = valgrind or shutil.which("valgrind")
    if tool is None:
        raise InstructionCountError("valgrind is not installed (apt install valgrind)")
    checkout = Path(checkout).resolve()
    python = python_of(checkout)
    _run(python, checkout, workload, 1, tool)
    base = parse_collected(_run(python, checkout, workload, 0, tool).stderr)
    counted = _run(python, checkout, workload, steps, tool)
    total = parse_collected(counted.stderr)
    return InstructionCount(checkout, workload, steps, (total - base) / steps, base,
                            "compiled: True" in counted.stdout)
