"""ubot_cli/train_strategy.py as a user runs it: every mistake is one line and exit 2 before
anything is written or trained; Ctrl-C (SIGINT) and SIGTERM leave a checkpoint that
``--resume`` goes on from, with the run's own config."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("torch", reason="needs the train extra (torch)")
pytest.importorskip("stable_baselines3", reason="needs the train extra (stable_baselines3)")

from agents.training import TrainConfig  # noqa: E402
from tests.cli.cli_helpers import (  # noqa: E402
    ROOT,
    assert_usage_error,
    ctrl_c_reaches_it,
    run_batch,
    snapshot,
)

TOOL = "ubot_cli.train_strategy"
TINY = ["--n-envs", "1", "--set", "n_steps=64", "--set", "batch_size=64", "--set", "n_epochs=1",
        "--set", "match_s=2.0", "--set", "net_arch=[8]", "--eval-every", "0",
        "--set", "checkpoint_every=0", "--opponent", "still", "--no-progress"]


def _fake_run(folder: Path, *, checkpoint: bool = True, **config: object) -> Path:
    """A run folder as train() leaves it (config.json, run.json, a checkpoint's name)."""
    (folder / "checkpoints").mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({**TrainConfig().to_dict(), **config}))
    (folder / "run.json").write_text(json.dumps({"id": "x", "started": "", "resumes": []}))
    if checkpoint:
        (folder / "checkpoints" / "model_256_steps.zip").write_bytes(b"not read by the checks")
    return folder


def _prepare(folder: Path) -> None:
    """The files a bad invocation finds in its folder."""
    _fake_run(folder / "run")
    _fake_run(folder / "fresh", checkpoint=False)
    _fake_run(folder / "broken", n_envs=0)
    (folder / "other").mkdir()
    (folder / "other" / "notes.txt").write_text("mine")
    (folder / "a_file").write_text("x")
    (folder / "fake.zip").write_text("no zip")
    (folder / "bad.toml").write_text("n_envs = = 2\n")
    (folder / "zero.toml").write_text("[train]\nn_envs = 0\n")


BAD = [  # (arguments, words the one line must hold)
    (["--n-envs", "0"], ["--n-envs", "at least 1"]),
    (["--total-steps", "1.5"], ["--total-steps", "not an integer"]),
    (["--seed", "-1"], ["--seed"]),
    (["--algorithm", "DQN"], ["--algorithm", "DQN"]),
    (["--prior", "champion"], ["--prior", "champion"]),
    (["--eval-every", "x"], ["--eval-every"]),
    (["--bogus"], ["--bogus"]),
    (["--set", "novalue"], ["--set", "key=value"]),
    (["--set", "foo=1"], ["foo", "unknown"]),
    (["--set", "vision=x"], ["--set vision", "vision"]),
    (["--set", "net_arch=[0]"], ["--set net_arch"]),
    (["--set", "n_envs=2.5"], ["--set n_envs", "integer"]),
    (["--set", "target_kl=-1"], ["target_kl"]),
    (["--set", "gamma=1.5"], ["gamma"]),
    (["--set", "match_s=0"], ["match_s"]),
    (["--set", "league_share=2"], ["league_share"]),
    (["--set", "residual_scale=[1, 2]"], ["residual_scale"]),
    (["--set", "log_std_init=inf"], ["log_std_init"]),
    (["--opponent", "nope"], ["--opponent", "nope"]),
    (["--opponent", "missing/policy.zip"], ["--opponent", "missing/policy.zip"]),
    (["--set", 'curriculum=[[100, "nobody"]]'], ["curriculum", "nobody"]),
    (["--set", "reward={goals = 1.0}"], ["reward", "goals"]),
    (["--set", "reward={goal = 'a'}"], ["reward", "goal"]),
    (["--set", "batch_size=100000"], ["batch_size"]),
    (["--set", "imitation_matches=2", "--prior", "baseline"], ["imitation_matches"]),
    (["--opponent", "self", "--set", "league_every=100"], ["opponent", "self"]),
    (["--config", "missing.toml"], ["--config", "missing.toml"]),
    (["--config", "bad.toml"], ["--config", "bad.toml", "TOML"]),
    (["--config", "zero.toml"], ["--config", "n_envs"]),
    (["--out", "run"], ["--out", "--overwrite", "--resume"]),
    (["--out", "fresh"], ["--out", "another training run", "--overwrite"]),
    (["--out", "other"], ["--out", "not empty"]),
    (["--out", "other", "--overwrite"], ["--out", "not empty"]),
    (["--out", "a_file"], ["--out", "not a folder"]),
    (["--resume", "nowhere"], ["--resume", "nowhere"]),
    (["--resume", "other"], ["--resume", "no training run"]),
    (["--resume", "a_file"], ["--resume", "a_file"]),
    (["--resume", "fake.zip"], ["--resume", "fake.zip"]),
    (["--resume", "fresh"], ["--resume", "no checkpoint"]),
    (["--resume", "run", "--set", "net_arch=[8]"], ["net_arch", "cannot change"]),
    (["--resume", "run", "--algorithm", "A2C"], ["algorithm", "cannot change"]),
    (["--resume", "run", "--n-envs", "0"], ["--n-envs"]),
    (["--resume", "run", "--set", "vision=x"], ["--set vision"]),
    (["--resume", "broken"], ["--resume", "n_envs"]),
    (["--resume", "run", "--out", "fresh"], ["--out", "another training run"]),
]


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    return run_batch(TOOL, [args for args, _ in BAD], tmp_path_factory.mktemp("bad"), _prepare)


@pytest.mark.parametrize("index", range(len(BAD)), ids=[" ".join(a) for a, _ in BAD])
def test_a_mistake_is_one_line_before_any_work(bad_runs, index) -> None:
    run, before = bad_runs[index]
    assert_usage_error(run, *BAD[index][1], before=before)


def test_help_is_quick(tool, tmp_path) -> None:
    run = tool(TOOL, "--help")
    assert run.returncode == 0 and "--resume" in run.stdout and run.seconds < 20
    assert list(tmp_path.iterdir()) == []


def _wait_for(condition, what: str, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"no {what} after {timeout} s"
        time.sleep(0.1)


# how the rollouts are collected: SB3's loop; in the match processes (a stop then comes in
# the middle of a rollout the learner waits for); two matches in one process
COLLECTORS = {"sb3": [], "workers": ["--set", "rollout_workers=true"],
              "grouped": ["--set", "rollout_workers=true", "--set", "match_processes=1",
                          "--n-envs", "2"]}


@pytest.mark.slow
@pytest.mark.parametrize("stop, collector", [
    (signal.SIGINT, "sb3"), (signal.SIGTERM, "sb3"), (signal.SIGTERM, "workers"),
    (signal.SIGINT, "workers"), (signal.SIGTERM, "grouped")],
    ids=["SIGINT", "SIGTERM", "SIGTERM-workers", "SIGINT-workers", "SIGTERM-grouped"])
def test_a_stopped_run_saves_a_checkpoint_and_resumes_with_its_own_config(
        tool, tmp_path, stop, collector) -> None:
    environment = {**os.environ, "PYTHONPATH": str(ROOT), "SDL_VIDEODRIVER": "dummy"}
    proc = subprocess.Popen([sys.executable, "-m", TOOL, "--out", "run",
                             "--total-steps", "1000000", *TINY, *COLLECTORS[collector]],
                            cwd=tmp_path, env=environment, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
            preexec_fn=ctrl_c_reaches_it)
    try:
        # learn() has started once its TensorBoard folder exists, and finished a rollout
        # once SB3 has logged to it (rollouts in the match processes count their steps when
        # the whole rollout is in); then let it go on a while
        def logged() -> bool:
            return any(f.stat().st_size > 200
                       for f in (tmp_path / "run" / "tb").glob("run_*/events*"))

        _wait_for(logged, "rollout")
        time.sleep(1.0)
        proc.send_signal(stop)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 128 + stop, err
    assert "Traceback" not in err
    checkpoints = list((tmp_path / "run" / "checkpoints").glob("model_*_steps.zip"))
    assert len(checkpoints) == 1, err
    step = int(checkpoints[0].name.split("_")[1])
    assert step > 0
    assert (f"saved run/checkpoints/model_{step}_steps.zip; go on with: "
            f"python -m {TOOL} --resume run") in err
    assert not [p for p in (tmp_path / "run").rglob(".*")], "a temporary file was left"

    # a new run does not write into it
    before = snapshot(tmp_path)
    assert_usage_error(tool(TOOL, "--out", "run", *TINY, cwd=tmp_path), "--out", before=before)

    # resumed: only --total-steps given; everything else is the run's own
    more = step + 128
    resumed = tool(TOOL, "--resume", "run", "--total-steps", str(more), "--no-progress",
                   cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert (config["total_steps"], config["n_steps"], config["match_s"], config["net_arch"],
            config["opponent"], config["n_envs"], config["eval_every"],
            config["checkpoint_every"]) == (more, 64, 2.0, [8], "still",
                                            2 if collector == "grouped" else 1, 0, 0)
    assert config["rollout_workers"] is (collector != "sb3")
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["resumes"] == [{"at": run["resumes"][0]["at"], "step": step,
                               "from": f"run/checkpoints/model_{step}_steps.zip",
                               "changed": {"total_steps": more}}]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["steps"] >= more
    from agents.learned import read_policy_info

    trained_with = read_policy_info(tmp_path / "run" / "final.zip")["trained_with"]
    assert trained_with == config  # the policy file records the config it ran with
