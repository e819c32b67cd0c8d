"""The benchmarks' rows with teams and training: the 2v2 env as teams play it, SB3's vector
envs and PPO.

What ``ubot_cli.bench`` (``make bench``) and ``ubot_cli.bench_env`` time; the world's own
rows (bare pymunk, the plant, the arena) are in :mod:`ubot_env.benchmark`. The PPO rows need
the ``train`` extra.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from typing import Any

import numpy as np

import ubot_compiled as compiled
from agents.registry import make_team
from agents.team import play_match
from ubot_env.referee import MatchRules
from ubot_env.soccer import UbotSoccer2v2


def bench_env(seconds: float, blue: str, yellow: str, seed: int,
              vision: str) -> tuple[float, int, float]:
    """Wall seconds and env steps for one match of ``seconds`` (its one reset included),
    and the wall seconds inside ``env.step`` alone (the stack, without the teams' policies)."""
    env = UbotSoccer2v2(rules=MatchRules(duration_s=seconds), vision=vision)
    steps = 0
    in_step = 0.0
    step = env.step

    def timed_step(actions):
        nonlocal steps, in_step
        begin = time.perf_counter()
        out = step(actions)
        in_step += time.perf_counter() - begin
        steps += 1
        return out

    env.step = timed_step
    start = time.perf_counter()
    play_match(env, make_team(blue), make_team(yellow), seed=seed)
    return time.perf_counter() - start, steps, in_step


TICK_S = 0.020  # s; the firmware period (paper Sec. 3.3)


def _as_training_runs(model: Any) -> Any:
    """``model``'s learner as ``agents.training`` runs one: its linear layers on the
    default backend, this process keeping freed memory; returns the model."""
    from agents.allocator import keep_freed_memory
    from agents.linear_backend import use_linear_backend
    from agents.training import TrainConfig

    keep_freed_memory()
    use_linear_backend(model.policy, TrainConfig.linear_backend)
    return model


def bench_ppo(decisions: int) -> float:
    """Robot-decisions per second of SB3 PPO training on one match in this process."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.training_env import SharedPolicyVecEnv, TeamEnv

    torch.set_num_threads(1)
    env = SharedPolicyVecEnv(DummyVecEnv([lambda: TeamEnv("baseline")]))
    model = _as_training_runs(PPO("MlpPolicy", env, n_steps=512, batch_size=512, n_epochs=5,
                                  device="cpu", seed=0, policy_kwargs={"net_arch": [256, 256]}))
    model.learn(1024)  # warm up: imports, first compile
    start = time.perf_counter()
    model.learn(decisions, reset_num_timesteps=False)
    wall = time.perf_counter() - start
    env.close()
    return decisions / wall


def rollout_clock(warmup: int):
    """An SB3 callback that adds up the time spent collecting (``collecting``, s) after the
    first ``warmup`` rollouts, and notes when the first rollout after them began
    (``measured_from``, ``time.perf_counter``)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class RolloutClock(BaseCallback):
        def _on_training_start(self) -> None:
            self.collecting, self.began, self.count, self.measured_from = 0.0, 0.0, 0, 0.0

        def _on_rollout_start(self) -> None:
            self.began = time.perf_counter()
            if self.count == warmup:
                self.measured_from = self.began

        def _on_rollout_end(self) -> None:
            self.count += 1
            if self.count > warmup:
                self.collecting += time.perf_counter() - self.began

        def _on_step(self) -> bool:
            return True

    return RolloutClock()


def bench_ppo_both_cores(opponent: str, rollouts: int, n_envs: int = 4,
                         rollout_workers: bool = False, match_processes: int = 0) -> dict:
    """PPO as ``agents.training`` runs it, over both cores (its torch threads by phase):
    robot-decisions per second while collecting (rollouts only) and overall (with the
    updates), after one warm-up rollout. ``rollout_workers``: the match processes play the
    rollouts (``agents.worker_rollouts``); ``match_processes``: that many matches a
    process (0: one each)."""
    import torch
    from stable_baselines3 import PPO

    from agents.training import TrainConfig, UpdateThreads
    from agents.training_env import make_team_vec_env
    from agents.worker_rollouts import use_rollout_workers

    torch.set_num_threads(1)
    venv = make_team_vec_env(n_envs, opponent, seed=0, prior="baseline",
                             processes=match_processes or None)
    model = _as_training_runs(PPO("MlpPolicy", venv, n_steps=512, batch_size=1024, n_epochs=5,
                                  device="cpu", seed=0, policy_kwargs={"net_arch": [256, 256]}))
    if rollout_workers:
        use_rollout_workers(model)
    per_rollout = venv.num_envs * 512
    model.learn(per_rollout)  # warm up: the workers' imports, the first rollout
    clock = rollout_clock(warmup=0)
    start = time.perf_counter()
    threads = UpdateThreads(TrainConfig.torch_threads, TrainConfig.update_threads)
    model.learn(rollouts * per_rollout, reset_num_timesteps=False, callback=[threads, clock])
    wall = time.perf_counter() - start
    venv.close()
    decisions = rollouts * per_rollout
    return {"collecting": decisions / clock.collecting, "overall": decisions / wall}


def bench_recipe_ppo(config_name: str, rollouts: int, rollout_workers: bool,
                     match_processes: int = 0) -> dict:
    """PPO as a shipped recipe trains (``agents/configs/<config_name>.toml``: its network,
    features, codec and matches, from a fresh model), its rollouts collected by SB3's loop
    or in the match processes (``rollout_workers``), the matches in ``match_processes``
    processes (0: one each): robot-decisions per second while collecting and overall,
    after one warm-up rollout."""
    import tempfile
    from pathlib import Path

    import torch
    from stable_baselines3.common.vec_env import VecMonitor

    from agents.allocator import keep_freed_memory
    from agents.training import TrainConfig, build_model, make_callbacks
    from agents.training_env import make_team_vec_env
    from agents.worker_rollouts import use_rollout_workers
    from ubot_env.shipped import shipped_file

    config = TrainConfig.from_file(shipped_file("agents", f"configs/{config_name}.toml"),
                                   eval_every=0, checkpoint_every=0, stages=[],
                                   imitation_matches=0, imitation_rounds=0,
                                   critic_warmup_rollouts=0, start_from=None,
                                   rollout_workers=rollout_workers,
                                   match_processes=match_processes)
    torch.set_num_threads(config.torch_threads)
    keep_freed_memory()  # as training runs
    venv = VecMonitor(make_team_vec_env(config.n_envs, opponent=config.opponent, seed=0,
                                        processes=config.match_processes or None,
                                        **config.env_kwargs()))
    model = build_model(config, venv, None)
    if rollout_workers:
        use_rollout_workers(model)
    per_rollout = config.n_steps * venv.num_envs
    clock = rollout_clock(warmup=1)
    with tempfile.TemporaryDirectory() as out:
        callbacks = make_callbacks(config, Path(out)) + [clock]
        model.learn((rollouts + 1) * per_rollout, callback=callbacks)
        wall = time.perf_counter() - clock.measured_from
    venv.close()
    decisions = rollouts * per_rollout
    return {"collecting": decisions / clock.collecting, "overall": decisions / wall}


def plain_python_row(seconds: float, repeats: int) -> dict:
    """The env row with baseline actions in a subprocess that ignores the compiled build."""
    code = ("import json; from agents.benchmark import env_row; "
            f"print(json.dumps(env_row('baseline', 'baseline', {seconds!r}, {repeats!r})))")
    env = {**os.environ, compiled.PURE_ENV: "1"}
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(run.stdout.splitlines()[-1])


def env_row(blue: str, yellow: str, seconds: float, repeats: int) -> dict:
    """The stack's µs per tick (``env.step`` alone), best of ``repeats`` matches, and the
    teams' own µs per tick beside it."""
    ticks = int(seconds / TICK_S)
    bench_env(2.0, blue, yellow, 0, "ssl")  # warm up
    runs = [bench_env(seconds, blue, yellow, seed, "ssl") for seed in range(repeats)]
    wall, steps, in_step = min(runs, key=lambda run: run[2])
    return {"us_per_tick": in_step / ticks * 1e6, "env_steps_per_s": steps / in_step,
            "teams_us_per_tick": (wall - in_step) / ticks * 1e6}


def bench_vec_scaling(n_envs: int, steps: int) -> float:
    """Env steps per second of ``n_envs`` match processes (SubprocVecEnv), random actions."""
    from agents.training_env import make_team_vec_env

    venv = make_team_vec_env(n_envs, "random", seed=0, subprocess=True)
    venv.reset()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, venv.num_envs, 6))
    for k in range(10):
        venv.step(actions[k])
    start = time.perf_counter()
    for k in range(steps):
        venv.step(actions[k])
    wall = time.perf_counter() - start
    venv.close()
    return steps * n_envs / wall
