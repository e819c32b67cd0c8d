"""MatchProcesses: several matches to a process, the same vector env as SB3's
SubprocVecEnv of one match a process (bit for bit), by match index."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="needs the train extra (stable_baselines3)")

from agents.match_processes import MatchProcesses  # noqa: E402
from agents.training_env import make_team_vec_env  # noqa: E402
from ubot_env.referee import MatchRules  # noqa: E402

SHORT = {"rules": MatchRules(duration_s=2.0)}  # 20 decisions: an end and a reset in 30 steps


def test_two_matches_a_process_give_what_one_a_process_gives() -> None:
    grouped = make_team_vec_env(4, "baseline", seed=3, processes=2, **SHORT)
    alone = make_team_vec_env(4, "baseline", seed=3, **SHORT)
    assert isinstance(grouped.venv, MatchProcesses) and grouped.num_envs == alone.num_envs == 8
    rng = np.random.default_rng(0)
    try:
        np.testing.assert_array_equal(grouped.reset(), alone.reset())
        ends = 0
        for _ in range(30):
            actions = rng.uniform(-1, 1, (8, 6)).astype(np.float32)
            a, b = grouped.step(actions), alone.step(actions)
            for x, y in zip(a[:3], b[:3], strict=True):  # observations, rewards, dones
                np.testing.assert_array_equal(x, y)
            for x, y in zip(a[3], b[3], strict=True):
                assert x.keys() == y.keys() and x["score"] == y["score"]
                if "terminal_observation" in x:
                    ends += 1
                    np.testing.assert_array_equal(x["terminal_observation"],
                                                  y["terminal_observation"])
        assert ends == 8  # every robot's match ended once, and went on from a reset
        # by match index, robots mapped to matches as before
        assert grouped.get_attr("team", indices=[1, 2, 7]) == alone.get_attr(
            "team", indices=[1, 2, 7])
        grouped.env_method("set_opponent", "still", indices=[4])  # match 2, in process 1
        assert grouped.venv.get_attr("_next_opponent")[2] is not None
        assert all(o is None for k, o in enumerate(grouped.venv.get_attr("_next_opponent"))
                   if k != 2)
        assert grouped.venv.env_is_wrapped(object, indices=[0, 3]) == [False, False]
    finally:
        grouped.close()
        alone.close()


def test_the_processes_must_divide_the_matches() -> None:
    with pytest.raises(ValueError, match="3 processes must divide the 4 envs"):
        make_team_vec_env(4, "still", processes=3)


def test_a_failure_in_a_match_process_is_raised_with_its_traceback() -> None:
    venv = make_team_vec_env(2, "still", seed=0, processes=1, **SHORT)
    try:
        venv.reset()
        failed = r"(?s)a match process failed:.*must have shape \(2, 6\)"
        with pytest.raises(RuntimeError, match=failed):
            venv.venv.step(np.zeros((2, 3, 6), np.float32))  # three rows for two robots
        assert venv.venv.get_attr("team", indices=[0, 1])  # every pipe clear: it goes on
    finally:
        venv.close()


def _thread_pools(env: object) -> list[tuple[str, int]]:
    """In a match process: each thread pool loaded there and its threads, torch's too."""
    import threadpoolctl
    import torch

    return [(pool["internal_api"], pool["num_threads"])
            for pool in threadpoolctl.threadpool_info()] + [("torch", torch.get_num_threads())]


@pytest.mark.parametrize("processes", [None, 1], ids=["a match a process", "two a process"])
def test_a_match_process_keeps_numpy_and_torch_to_one_thread(processes: int | None) -> None:
    # numpy's OpenBLAS spreads a product of a few rows over every core, and its threads
    # spin: the rollout workers' numpy policy then fights the other match processes
    venv = make_team_vec_env(2, "still", seed=0, processes=processes, **SHORT)
    try:
        pools = venv.venv.env_method("run", _thread_pools, indices=[0, 1])
    finally:
        venv.close()
    for per_process in pools:
        assert ("openblas", 1) in per_process and ("torch", 1) in per_process
        assert all(threads == 1 for _, threads in per_process), per_process
