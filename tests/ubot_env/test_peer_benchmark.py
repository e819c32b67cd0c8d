"""ubot_env/peer_benchmark.py: the rounds' order and arithmetic on made-up timings, a peer's
worker under another python, and a few real steps of our own systems."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest

from ubot_env import peer_benchmark
from ubot_env.peer_benchmark import (
    PeerUnavailable,
    Worker,
    open_system,
    rotation,
    rounds_of,
    steps_for,
    summary,
)


class MadeUp:
    """A system whose runs take the wall seconds it is given, one after another."""

    def __init__(self, step_s: float, walls: list[float], log: list[str], name: str) -> None:
        self.step_s, self.version = step_s, "made up"
        self._walls, self._log, self._name = list(walls), log, name

    def run(self, steps: int) -> float:
        self._log.append(self._name)
        wall = self._walls.pop(0)
        if wall < 0:
            raise PeerUnavailable("it fell over")
        return wall

    def close(self) -> None:
        pass


def test_each_round_runs_every_system_once_in_a_rotating_order() -> None:
    assert [rotation("abc", k) for k in range(4)] == [
        ["a", "b", "c"], ["b", "c", "a"], ["c", "a", "b"], ["a", "b", "c"]]
    log: list[str] = []
    systems = {n: MadeUp(0.1, [1.0] * 3, log, n) for n in ("ubot", "vmas", "rsoccer")}
    rounds_of(systems, dict.fromkeys(systems, 10), 3)
    assert log == ["ubot", "vmas", "rsoccer", "vmas", "rsoccer", "ubot",
                   "rsoccer", "ubot", "vmas"]


def test_factors_and_the_median_of_per_round_ratios() -> None:
    log: list[str] = []
    # ubot: 100 steps of 0.1 s in 0.5, 1.0, 0.25 s -> 20, 10, 40 × real time
    # peer: 100 steps of 0.025 s in 0.25, 1.25, 0.5 s -> 10, 2, 5 × real time
    systems = {"ubot": MadeUp(0.1, [0.5, 1.0, 0.25], log, "ubot"),
               "rsoccer": MadeUp(0.025, [0.25, 1.25, 0.5], log, "rsoccer")}
    factors, failed = rounds_of(systems, {"ubot": 100, "rsoccer": 100}, 3)
    assert failed == {}
    assert factors["ubot"] == pytest.approx([20.0, 10.0, 40.0])
    assert factors["rsoccer"] == pytest.approx([10.0, 2.0, 5.0])
    rows = summary(factors)
    ubot, peer = rows["ubot"], rows["rsoccer"]
    assert (ubot["rtf_min"], ubot["rtf_median"], ubot["rtf_max"]) == \
        pytest.approx((10.0, 20.0, 40.0))
    assert (peer["rtf_min"], peer["rtf_median"], peer["rtf_max"]) == \
        pytest.approx((2.0, 5.0, 10.0))
    assert ubot["ratio_of_reference"] == pytest.approx(1.0)
    # per round 2, 5 and 8: the median is 5, where the ratio of the medians would be 4
    assert peer["ratio_of_reference"] == pytest.approx(5.0)
    assert summary({"ubot": [20.0, 10.0], "vmas": [5.0, 1.0]})["vmas"][
        "ratio_of_reference"] == pytest.approx(7.0)  # the median of 4 and 10


def test_a_system_that_fails_is_left_out_from_then_on() -> None:
    log: list[str] = []
    systems = {"ubot": MadeUp(0.1, [1.0, 1.0, 1.0], log, "ubot"),
               "vmas": MadeUp(0.1, [2.0, -1.0], log, "vmas")}
    factors, failed = rounds_of(systems, {"ubot": 10, "vmas": 10}, 3)
    assert factors["vmas"] == [pytest.approx(0.5), None, None]
    assert failed == {"vmas": "failed in round 2: it fell over"}
    rows = summary(factors)
    assert rows["vmas"]["ratio_of_reference"] == pytest.approx(2.0)  # round 1 only
    assert "x" not in summary({"ubot": [1.0], "x": [None]})


def test_the_step_count_comes_from_a_warmed_up_rate() -> None:
    class Steady:
        step_s, version = 0.1, "steady"

        def __init__(self) -> None:
            self.calls: list[int] = []

        def run(self, steps: int) -> float:
            self.calls.append(steps)
            return steps * 1e-3  # 1 ms a step

        def close(self) -> None:
            pass

    steady = Steady()
    assert steps_for(steady, 2.0) == 2000
    assert steady.calls[0] == peer_benchmark.WARMUP_STEPS  # the warm-up, not counted
    assert steady.calls[-1] * 1e-3 >= 0.2


def _missing(module: str) -> bool:
    return importlib.util.find_spec(module) is None


def test_a_peer_that_is_not_there_is_unavailable_with_the_reason() -> None:
    with pytest.raises(PeerUnavailable, match="/nowhere/bin/python: no such file"):
        open_system("rsoccer", 0, None, "/nowhere/bin/python")
    if _missing("rsoccer_gym"):
        with pytest.raises(PeerUnavailable, match="is not installed here"):
            open_system("rsoccer", 0, None)


@pytest.mark.skipif(not _missing("rsoccer_gym"), reason=(
    "rSoccer is installed in this python (the project never installs it: `make peers` puts "
    "it in a venv of its own), so no python at hand lacks it"))
def test_a_worker_under_a_python_without_the_peer_says_what_is_missing() -> None:
    with pytest.raises(PeerUnavailable, match=f"{sys.executable} could not make it: "
                                              r"\w+ is not installed there"):
        Worker(sys.executable, "rsoccer", 0, None)


def test_a_worker_steps_a_system_and_pins_itself() -> None:
    """Bare pymunk through the worker protocol (the same path as a peer's), under this
    python: pinned to this process's last core, a few steps timed."""
    core = max(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    worker = Worker(sys.executable, "pymunk", 0, core)
    try:
        assert worker.step_s == pytest.approx(0.02)
        assert worker.version.startswith("pymunk")
        if core is not None:
            assert worker.cores == [core]
        assert 0 < worker.run(5) < 5.0
    finally:
        worker.close()


def test_our_own_env_steps_in_this_process() -> None:
    ubot = open_system("ubot", 0, None)
    assert ubot.step_s == pytest.approx(0.1)
    assert 0 < ubot.run(3) < 10.0


def test_pinned_restores_the_cores_it_found() -> None:
    if not hasattr(os, "sched_getaffinity"):
        pytest.skip("os.sched_getaffinity is Linux-only: elsewhere the bench does not pin")
    before = os.sched_getaffinity(0)
    core = max(before)
    with peer_benchmark.pinned(core):
        assert os.sched_getaffinity(0) == {core}
    assert os.sched_getaffinity(0) == before


REAL_PEERS = [  # name, the variable naming its python, one step's simulated seconds, package
    ("rsoccer", "UBOT_RSOCCER_PYTHON", 0.025, "rsoccer-gym"),  # 5 ODE substeps of 5 ms
    ("vmas", "UBOT_VMAS_PYTHON", 0.1, "vmas"),  # football's world.dt
]
PEERS_BUILT = Path(__file__).resolve().parents[2] / "out" / "peers"  # where `make peers` builds


@pytest.mark.parametrize(("name", "variable", "step_s", "package"), REAL_PEERS,
                         ids=[peer[0] for peer in REAL_PEERS])
def test_a_real_peer_steps_with_its_own_step_length(name, variable, step_s, package) -> None:
    """The peers themselves, where they are built (docs/performance.md, 'Building the
    peers') and the variable names the python of their venv: the real-time factors stand
    on these step lengths."""
    built = PEERS_BUILT / f"{name}-venv" / "bin" / "python"
    python = os.environ.get(variable) or (str(built) if built.is_file() else None)
    if not python:
        pytest.skip(f"{package} is not built: `make peers` builds it into {PEERS_BUILT} (a few "
                    f"minutes, Debian's ODE and PyPI), or {variable} names its python")
    system = open_system(name, 0, None, python)
    try:
        assert system.step_s == pytest.approx(step_s)
        assert system.version.startswith(f"{package} ")
        assert 0 < system.run(20) < 30.0
    finally:
        system.close()
