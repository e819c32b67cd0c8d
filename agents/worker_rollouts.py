"""On-policy rollouts collected inside the match processes: each runs the policy itself.

SB3's ``collect_rollouts`` steps every match in lock-step from the learner's process: for
each 100 ms decision it computes the actions of all robots, sends them down a pipe, and
waits for the slowest match. On two cores that leaves both idle a third of the time (the
learner's forward pass, then the pipes' round trips; docs/performance.md). During a rollout
the policy does not change, so each match process can run a copy of it for the whole
rollout and send back what the rollout buffer needs, once:

* :func:`collect_in_workers` replaces ``model.collect_rollouts`` (:func:`use_rollout_workers`
  installs it): the policy goes to every match process at the start of a rollout, each plays
  ``n_steps`` decisions on its own (a process with several matches,
  ``agents.match_processes``, one forward pass for all their robots a step), and the learner
  fills its ``RolloutBuffer`` from what they return, robot by robot as SB3 would (the same
  observations, unclipped actions, rewards with the time-limit bootstrap, episode starts,
  values and log-probabilities);
* the callbacks then see every step as they would in SB3's loop (``on_step`` with that step's
  ``infos`` and ``dones``, the step count advancing), only after the rollout instead of
  during it, so a callback that stops training ends it at the same step;
* episode statistics (``rollout/ep_rew_mean``) are kept as ``VecMonitor`` keeps them.

The policy is played in numpy (``agents.numpy_policy``: the same arithmetic at a fraction of
torch's cost for a few rows), or through torch where it is not one that module knows. The
actions are drawn in the match processes from a generator seeded from the model's seed, the
rollout and the match, so a run is repeatable; it is not the same sequence of draws as
SB3's loop, so the same seed gives another (equally valid) run.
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


def _run_everywhere(venv: Any, per_env_args: list[tuple], starts: np.ndarray) -> list[dict]:
    """:func:`play_segments` wherever the matches are, all at once; one result per match, in
    match order. ``per_env_args``: (spec, weights, steps, gamma, seed) for match ``k`` (a
    process running several matches takes its first one's seed); ``starts``: per match,
    whether each robot's next decision begins an episode."""
    from agents.match_processes import MatchProcesses, end_processes

    if isinstance(venv, MatchProcesses):
        k = venv.per_process
        parts = venv.run(play_segments, [
            (*per_env_args[p * k], [starts[i].tolist() for i in range(p * k, (p + 1) * k)])
            for p in range(len(venv.remotes))])
        return [result for part in parts for result in part]
    remotes = getattr(venv, "remotes", None)
    if remotes is None:  # a DummyVecEnv: in turn, here
        return [env.run(play_segment, *args, starts[k].tolist())
                for k, (env, args) in enumerate(zip(venv.envs, per_env_args, strict=True))]
    for k, (remote, args) in enumerate(zip(remotes, per_env_args, strict=True)):
        remote.send(("env_method", ("run", (play_segment, *args, starts[k].tolist()), {})))
    try:
        results = [remote.recv() for remote in remotes]
    except BaseException:
        # A stop (Ctrl-C, SIGTERM) mid-rollout: a pipe may be half read and a process
        # blocked sending its rollout, so end the match processes (the learner's model is
        # whole: the checkpoint is saved from it) and mark the env closed
        end_processes(venv)
        raise
    return results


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
    parts = _run_everywhere(shared.venv, [
        (spec, weights, n_rollout_steps, float(self.gamma), seed + k)
        for k in range(shared.venv.num_envs)], starts)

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
    """:func:`play_segments` for one match."""
    return play_segments([env], spec, weights, steps, gamma, seed, [starts])[0]


def _policy(spec: bytes, weights: bytes) -> Any:
    """The policy a match process plays: built once per process (again if ``spec``
    changes), ``weights`` loaded anew each rollout."""
    import pickle

    import torch

    if _STATE.get("spec") != spec:
        policy_class, observation_space, action_space, lr_schedule, kwargs = pickle.loads(spec)
        _STATE["policy"] = policy_class(observation_space, action_space, lr_schedule, **kwargs)
        _STATE["spec"] = spec
    policy = _STATE["policy"]
    policy.load_state_dict(torch.load(io.BytesIO(weights), weights_only=True))
    policy.set_training_mode(False)
    return policy


def _deciders(policy: Any, seed: int) -> tuple[Any, Any]:
    """``decide(obs) -> (actions, values, log_probs)`` and ``value(obs) -> values`` for rows
    of observations, as numpy arrays: in numpy (``agents.numpy_policy``, about a tenth of
    the cost) where the policy is one it knows, its draws from a numpy generator seeded with
    ``seed``, else through torch, from the process's torch generator seeded with it."""
    import torch

    from agents.numpy_policy import numpy_policy

    fast = numpy_policy(policy)
    if fast is not None:
        rng = np.random.default_rng(seed)
        return (lambda obs: fast.step(obs, rng)), fast.values
    torch.manual_seed(seed)  # the match process's own generator: nothing else draws from it

    def decide(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        with torch.no_grad():
            actions, values, log_probs = policy(torch.as_tensor(obs))
        return actions.numpy(), values.numpy().reshape(-1), log_probs.numpy().reshape(-1)

    def value(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return policy.predict_values(torch.as_tensor(obs)).numpy().reshape(-1)

    return decide, value


def play_segments(envs: list, spec: bytes, weights: bytes, steps: int, gamma: float,
                  seed: int, starts: list[list[bool]]) -> list[dict]:
    """In a match process: play ``steps`` decisions of the policy (built from ``spec``, with
    ``weights``) on the TeamEnvs ``envs`` from where they stand, one forward pass for all of
    their robots a step, the actions drawn from a generator seeded with ``seed``
    (:func:`_deciders`); return, per match, per step and robot, what SB3's loop would have
    put into the rollout buffer and given the callbacks (``starts``: per match, whether each
    robot's next decision begins an episode)."""
    decide, value = _deciders(_policy(spec, weights), seed)
    low, high = envs[0].action_space.low, envs[0].action_space.high
    robots = envs[0].observation_space.shape[0]
    stats = [_STATE.setdefault(("episode", id(env)), {  # each match's own (a process may
        "r": np.zeros(robots), "l": 0, "t0": time.perf_counter()}) for env in envs]  # have several)
    for stat, start in zip(stats, starts, strict=True):
        if all(start):  # a fresh episode (after a reset the learner asked for, too)
            stat.update(r=np.zeros(robots), l=0)
    obs = [env.current_observation() for env in envs]
    out: list[dict[str, Any]] = [{k: [] for k in ("obs", "actions", "rewards", "starts",
                                                  "values", "log_probs", "dones", "infos")}
                                 for _ in envs]
    episode_start = [np.asarray(start, dtype=np.float32) for start in starts]
    flags = {done: (np.full(robots, done), np.full(robots, float(done), np.float32))
             for done in (False, True)}  # never written to: shared by the steps' rows
    slices = [slice(k * robots, (k + 1) * robots) for k in range(len(envs))]
    lows, highs = np.tile(low, (len(envs), 1)), np.tile(high, (len(envs), 1))
    for _ in range(steps):
        actions, values, log_probs = decide(np.concatenate(obs))
        clipped = np.minimum(np.maximum(actions, lows), highs)  # np.clip's, for less
        for k, env in enumerate(envs):
            rows = slices[k]
            new_obs, _, terminated, truncated, info = env.step(clipped[rows])
            rewards = info["agent_rewards"][:robots].astype(np.float32)
            done = terminated or truncated
            stat = stats[k]
            stat["r"] += rewards
            stat["l"] += 1
            infos = _robot_infos(info, robots, truncated and not terminated)
            if done:
                elapsed = round(time.perf_counter() - stat["t0"], 6)
                for r, robot_info in enumerate(infos):
                    robot_info["terminal_observation"] = new_obs[r]
                    robot_info["episode"] = {"r": round(float(stat["r"][r]), 6),
                                             "l": stat["l"], "t": elapsed}
                if truncated and not terminated:  # bootstrap the cut-off return (SB3 #633)
                    rewards = rewards + gamma * value(new_obs).astype(np.float32)
                stat["r"][:], stat["l"] = 0.0, 0
                new_obs, _ = env.reset()
            mine = out[k]
            mine["obs"].append(obs[k])
            mine["actions"].append(actions[rows])
            mine["rewards"].append(rewards)
            mine["starts"].append(episode_start[k])
            mine["values"].append(values[rows])
            mine["log_probs"].append(log_probs[rows])
            mine["dones"].append(flags[done][0])
            mine["infos"].append(infos)
            obs[k] = new_obs
            episode_start[k] = flags[done][1]
    results = []
    for k, mine in enumerate(out):
        result = {key: np.stack(v) for key, v in mine.items() if key != "infos"}
        result["infos"], result["last_obs"] = mine["infos"], np.asarray(obs[k], np.float32)
        results.append(result)
    return results


def _robot_infos(info: dict, robots: int, cut_off: bool) -> list[dict]:
    """One info per robot, as ``SharedPolicyVecEnv.step_wait`` gives them."""
    from agents.training_env import robot_info

    infos = [robot_info(info, r) for r in range(robots)]
    for mine in infos:
        mine["TimeLimit.truncated"] = cut_off
    return infos


__all__ = ["use_rollout_workers", "collect_in_workers", "play_segment", "play_segments"]
