"""On-policy rollouts collected inside the match processes: each runs the policy itself.

SB3's ``collect_rollouts`` steps every match in lock-step from the learner's process: for
each 100 ms decision it computes the actions of all robots, sends them down a pipe, and
waits for the slowest match. On two cores that leaves both idle a third of the time (the
learner's forward pass, then the pipes' round trips; docs/performance.md). During a rollout
the policy does not change, so each match process can run a copy of it for the whole
rollout and send back what the rollout buffer needs, once:

* :func:`collect_in_workers` replaces ``model.collect_rollouts`` (:func:`use_rollout_workers`
  installs it): the policy goes to every match process at the start of a rollout, each plays
  ``n_steps`` decisions on its own, and the learner fills its ``RolloutBuffer`` from what they
  return, robot by robot as SB3 would (the same observations, unclipped actions, rewards
  with the time-limit bootstrap, episode starts, values and log-probabilities);
* the callbacks then see every step as they would in SB3's loop (``on_step`` with that step's
  ``infos`` and ``dones``, the step count advancing), only after the rollout instead of
  during it, so a callback that stops training ends it at the same step;
* episode statistics (``rollout/ep_rew_mean``) are kept as ``VecMonitor`` keeps them.

The actions are drawn in the match processes, each process's torch generator seeded from
the model's seed, the rollout and the match, so a run is repeatable; it is not the same
sequence of draws as SB3's loop, so the same seed gives another (equally valid) run.
"""

from __future__ import annotations

import io
import time
import types
from typing import Any

import numpy as np

_STATE: dict[str, Any] = {}  # in a match process: its policy copy, its episode's statistics


def use_rollout_workers(model: Any) -> Any:
    """Make ``model`` (PPO or A2C on a ``SharedPolicyVecEnv`` of ``SubprocVecEnv`` matches)
    collect its rollouts in the match processes; returns the model."""
    if getattr(model, "use_sde", False):
        raise ValueError("rollout workers draw plain Gaussian actions: not with use_sde")
    if _shared(model.get_env()) is None:
        raise ValueError("rollout workers need the training env of make_team_vec_env "
                         f"(a SharedPolicyVecEnv), not {type(model.get_env()).__name__}")
    model.collect_rollouts = types.MethodType(collect_in_workers, model)
    return model


def _shared(env: Any) -> Any:
    from agents.training_env import SharedPolicyVecEnv

    while env is not None and not isinstance(env, SharedPolicyVecEnv):
        env = getattr(env, "venv", None)
    return env


def _policy_message(model: Any) -> tuple[bytes, bytes]:
    """How a match process builds the policy (its class and settings, pickled) and the
    weights to load into it (the state dict, ``torch.save``'d)."""
    import pickle

    import torch

    policy = model.policy
    spec = pickle.dumps((type(policy), policy.observation_space, policy.action_space,
                         model.lr_schedule, model.policy_kwargs))
    weights = io.BytesIO()
    torch.save(policy.state_dict(), weights)
    return spec, weights.getvalue()


def _run_everywhere(venv: Any, function: Any, per_env_args: list[tuple]) -> list[Any]:
    """``env.run(function, *args_k)`` in every match ``k`` at once: in the match processes
    of a ``SubprocVecEnv`` (all sent, then all received), or in turn for a ``DummyVecEnv``."""
    remotes = getattr(venv, "remotes", None)
    if remotes is None:
        return [env.run(function, *args) for env, args in zip(venv.envs, per_env_args,
                                                               strict=True)]
    for remote, args in zip(remotes, per_env_args, strict=True):
        remote.send(("env_method", ("run", (function, *args), {})))
    return [remote.recv() for remote in remotes]


def collect_in_workers(self: Any, env: Any, callback: Any, rollout_buffer: Any,
                       n_rollout_steps: int) -> bool:
    """``OnPolicyAlgorithm.collect_rollouts``, with the matches playing the policy in their
    own processes (module docstring). ``self`` is the model."""
    import torch

    shared = _shared(env)
    self.policy.set_training_mode(False)
    rollout_buffer.reset()
    callback.on_rollout_start()
    self._rollouts_in_workers = getattr(self, "_rollouts_in_workers", 0) + 1
    seed = (0 if self.seed is None else int(self.seed)) * 1_000_003 + \
        self._rollouts_in_workers * 1009
    spec, weights = _policy_message(self)
    starts = np.asarray(self._last_episode_starts, bool).reshape(
        shared.venv.num_envs, shared.robots_per_env)
    parts = _run_everywhere(shared.venv, play_segment, [
        (spec, weights, n_rollout_steps, float(self.gamma), seed + k, starts[k].tolist())
        for k in range(shared.venv.num_envs)])

    def joined(key: str) -> np.ndarray:  # (steps, robots): match k's robots at k·per...
        return np.concatenate([part[key] for part in parts], axis=1)

    obs, actions, rewards = joined("obs"), joined("actions"), joined("rewards")
    starts, values, log_probs = joined("starts"), joined("values"), joined("log_probs")
    dones = joined("dones")
    last_obs = np.concatenate([part["last_obs"] for part in parts])
    for t in range(n_rollout_steps):
        infos = [info for part in parts for info in part["infos"][t]]
        self.num_timesteps += env.num_envs
        callback.update_locals({"infos": infos, "dones": dones[t], "rewards": rewards[t],
                                "new_obs": obs[t + 1] if t + 1 < n_rollout_steps else last_obs})
        if not callback.on_step():
            return False
        self._update_info_buffer(infos, dones[t])
        rollout_buffer.add(obs[t], actions[t], rewards[t], starts[t],
                           torch.as_tensor(values[t]), torch.as_tensor(log_probs[t]))
    self._last_obs = last_obs
    self._last_episode_starts = dones[-1]
    with torch.no_grad():
        last_values = self.policy.predict_values(torch.as_tensor(last_obs))
    rollout_buffer.compute_returns_and_advantage(last_values=last_values, dones=dones[-1])
    callback.update_locals({"infos": infos, "dones": dones[-1]})
    callback.on_rollout_end()
    return True


def play_segment(env: Any, spec: bytes, weights: bytes, steps: int, gamma: float, seed: int,
                 starts: list[bool]) -> dict:
    """In a match process: play ``steps`` decisions of the policy (built from ``spec``, with
    ``weights``) on the TeamEnv ``env`` from where it stands, actions drawn from a generator
    seeded with ``seed``; return, per step and robot, what SB3's loop would have put into
    the rollout buffer and given the callbacks (``starts``: whether each robot's next
    decision begins an episode)."""
    import pickle

    import torch

    if _STATE.get("spec") != spec:  # built once per process (and again if it changes)
        policy_class, observation_space, action_space, lr_schedule, kwargs = pickle.loads(spec)
        _STATE["policy"] = policy_class(observation_space, action_space, lr_schedule, **kwargs)
        _STATE["spec"] = spec
    policy = _STATE["policy"]
    policy.load_state_dict(torch.load(io.BytesIO(weights), weights_only=True))
    policy.set_training_mode(False)
    torch.manual_seed(seed)  # the match process's own generator: nothing else draws from it
    low, high = env.action_space.low, env.action_space.high
    robots = env.observation_space.shape[0]
    stats = _STATE.setdefault(("episode", id(env)), {  # each match's own (a DummyVecEnv
        "r": np.zeros(robots), "l": 0, "t0": time.perf_counter()})  # has several in one)
    if all(starts):  # a fresh episode (after a reset the learner asked for, too)
        stats.update(r=np.zeros(robots), l=0)
    obs = env.current_observation()
    out: dict[str, Any] = {k: [] for k in ("obs", "actions", "rewards", "starts", "values",
                                           "log_probs", "dones", "infos")}
    episode_start = np.asarray(starts, dtype=np.float32)
    for _ in range(steps):
        with torch.no_grad():
            actions, values, log_probs = policy(torch.as_tensor(obs))
        actions = actions.numpy()
        new_obs, _, terminated, truncated, info = env.step(np.clip(actions, low, high))
        rewards = np.asarray(info["agent_rewards"][:robots], np.float32)
        done = terminated or truncated
        stats["r"] += rewards
        stats["l"] += 1
        infos = _robot_infos(info, robots, truncated and not terminated)
        if done:
            elapsed = round(time.perf_counter() - stats["t0"], 6)
            for r, robot_info in enumerate(infos):
                robot_info["terminal_observation"] = new_obs[r]
                robot_info["episode"] = {"r": round(float(stats["r"][r]), 6),
                                         "l": stats["l"], "t": elapsed}
            if truncated and not terminated:  # bootstrap the cut-off return (SB3 #633)
                with torch.no_grad():
                    rewards = rewards + gamma * policy.predict_values(
                        torch.as_tensor(new_obs)).numpy().reshape(-1).astype(np.float32)
            stats["r"][:], stats["l"] = 0.0, 0
            new_obs, _ = env.reset()
        out["obs"].append(obs)
        out["actions"].append(actions)
        out["rewards"].append(rewards)
        out["starts"].append(episode_start)
        out["values"].append(values.numpy().reshape(-1))
        out["log_probs"].append(log_probs.numpy().reshape(-1))
        out["dones"].append(np.full(robots, done))
        out["infos"].append(infos)
        obs = new_obs
        episode_start = np.full(robots, float(done), np.float32)
    result = {k: np.stack(v) for k, v in out.items() if k != "infos"}
    result["infos"], result["last_obs"] = out["infos"], np.asarray(obs, np.float32)
    return result


def _robot_infos(info: dict, robots: int, cut_off: bool) -> list[dict]:
    """One info per robot, as ``SharedPolicyVecEnv.step_wait`` gives them."""
    infos = []
    for r in range(robots):
        team = info["row_teams"][r]
        score = info["score"] if team == info["team"] else info["score"][::-1]
        infos.append({"team": team, "score": tuple(score), "reward_terms": info["reward_terms"][r],
                      "match_time_s": info["match_time_s"], "robot": r,
                      "TimeLimit.truncated": cut_off})
    return infos


__all__ = ["use_rollout_workers", "collect_in_workers", "play_segment"]
