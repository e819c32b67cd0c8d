"""An SB3 vector env of matches, several to a process: ``MatchProcesses``.

SB3's ``SubprocVecEnv`` runs one env per process. With four matches on two cores that is
four processes taking turns on two cores, and, when the policy runs where the matches are
(``agents.worker_rollouts``), four forward passes of two rows where two of four rows cost
about the same (docs/performance.md). ``MatchProcesses`` runs ``n`` matches in ``p``
processes, ``n / p`` each, and is otherwise the same vector env: the same observations,
rewards, ends, infos (``terminal_observation``, ``TimeLimit.truncated``), the same seeds
(``seed + k`` for match ``k``) and resets, and ``env_method``/``get_attr``/``set_attr`` by
match index. A process steps its matches one after another; ``run`` hands a function all of a
process's matches at once (what the rollout workers batch their forward pass over).
"""

from __future__ import annotations

import multiprocessing as mp
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper, VecEnv


def _serve(remote: Any, parent: Any, make: CloudpickleWrapper, count: int) -> None:
    """A match process: ``count`` envs from ``make``, commands from ``remote``."""
    parent.close()
    envs = [make.var() for _ in range(count)]
    handlers: dict[str, Callable[[Any], Any]] = {
        "step": lambda actions: [_step(env, a) for env, a in zip(envs, actions, strict=True)],
        "reset": lambda seeds_options: [
            env.reset(seed=seed, **({"options": options} if options else {}))
            for env, (seed, options) in zip(envs, seeds_options, strict=True)],
        "spaces": lambda _: (envs[0].observation_space, envs[0].action_space),
        "env_method": lambda d: [getattr(envs[i], d[0])(*d[1], **d[2]) for i in d[3]],
        "get_attr": lambda d: [getattr(envs[i], d[0]) for i in d[1]],
        "set_attr": lambda d: [setattr(envs[i], d[0], d[1]) for i in d[2]],
        "run": lambda d: d[0](envs, *d[1]),
        "render": lambda _: [env.render() for env in envs],
    }
    while True:
        try:
            command, data = remote.recv()
        except (EOFError, KeyboardInterrupt):
            break
        if command == "close":
            for env in envs:
                env.close()
            remote.close()
            break
        try:
            remote.send(handlers[command](data))
        except Exception:  # the learner raises it, with the match process's traceback
            remote.send(_Failure(traceback.format_exc()))


def end_processes(venv: Any) -> None:
    """End a vector env's match processes now (``MatchProcesses`` or SB3's
    ``SubprocVecEnv``; what is in them is lost) and mark it closed: after a stop in the
    middle of a step, where a pipe may be half read and ``close`` would wait forever."""
    for process in venv.processes:
        process.terminate()
    for process in venv.processes:
        process.join(timeout=10)
    venv.closed = True


class _Failure:
    """What a match process sends back when a command raised."""

    def __init__(self, text: str) -> None:
        self.text = text


def _answer(remote: Any) -> Any:
    return _checked([remote.recv()])[0]


def _checked(replies: list[Any]) -> list[Any]:
    """``replies``, or the first failure among them raised (after all were received, so
    every pipe is clear for the next command, or for close)."""
    for reply in replies:
        if isinstance(reply, _Failure):
            raise RuntimeError(f"a match process failed:\n{reply.text}")
    return replies


def _step(env: gymnasium.Env, action: Any) -> tuple:
    """One env step as SB3's ``SubprocVecEnv`` gives it: an end resets at once, the last
    observation kept in the info."""
    observation, reward, terminated, truncated, info = env.step(action)
    done = terminated or truncated
    info["TimeLimit.truncated"] = truncated and not terminated
    reset_info: dict = {}
    if done:
        info["terminal_observation"] = observation
        observation, reset_info = env.reset()
    return observation, reward, done, info, reset_info


class MatchProcesses(VecEnv):
    """``n_envs`` envs from ``make``, ``n_envs / processes`` to a process (module docstring).

    Args:
        make: builds one env (called in the match process).
        n_envs: the envs in all.
        processes: how many processes; it must divide ``n_envs``.
        start_method: ``multiprocessing``'s (``forkserver``, ``spawn``).
    """

    def __init__(self, make: Callable[[], gymnasium.Env], n_envs: int, processes: int,
                 start_method: str = "forkserver") -> None:
        if not isinstance(processes, int) or processes < 1 or n_envs % processes:
            raise ValueError(f"MatchProcesses: {processes!r} processes must divide the "
                             f"{n_envs} envs evenly")
        self.per_process = n_envs // processes
        context = mp.get_context(start_method)
        self.remotes, work = zip(*[context.Pipe() for _ in range(processes)], strict=True)
        self.processes = []
        for child, parent in zip(work, self.remotes, strict=True):
            process = context.Process(target=_serve, args=(
                child, parent, CloudpickleWrapper(make), self.per_process), daemon=True)
            process.start()
            self.processes.append(process)
            child.close()
        self.closed = self.waiting = False
        self._owing: list[int] = []
        self.remotes[0].send(("spaces", None))
        observation_space, action_space = _answer(self.remotes[0])
        super().__init__(n_envs, observation_space, action_space)

    # --- stepping --------------------------------------------------------------------------
    def _by_process(self, values: Sequence[Any]) -> list[list[Any]]:
        k = self.per_process
        return [list(values[p * k:(p + 1) * k]) for p in range(len(self.remotes))]

    def _send(self, command: str, per_process: dict[int, Any]) -> None:
        for p, data in per_process.items():
            self.remotes[p].send((command, data))
        self._owing = list(per_process)  # whose replies are still to come (close takes them)
        self.waiting = True

    def _receive(self) -> list[Any]:
        replies = []
        try:
            while self._owing:
                replies.append(self.remotes[self._owing[0]].recv())
                self._owing.pop(0)
        except BaseException:  # a stop (Ctrl-C, SIGTERM) mid-reply: a pipe may be half read
            self.terminate()
            raise
        self.waiting = False
        return _checked(replies)

    def terminate(self) -> None:
        """End the match processes now (what is in them is lost); the env is closed."""
        end_processes(self)
        self._owing, self.waiting = [], False

    def _everywhere(self, command: str, per_process: Sequence[Any]) -> list[Any]:
        self._send(command, dict(enumerate(per_process)))
        return self._receive()

    def step_async(self, actions: np.ndarray) -> None:
        self._send("step", dict(enumerate(self._by_process(actions))))

    def step_wait(self):
        results = [r for reply in self._receive() for r in reply]
        obs, rewards, dones, infos, self.reset_infos = zip(*results, strict=True)
        return (np.stack(obs), np.stack(rewards), np.stack(dones), list(infos))

    def reset(self):
        seeds_options = [(self._seeds[k], self._options[k]) for k in range(self.num_envs)]
        results = [r for part in self._everywhere("reset", self._by_process(seeds_options))
                   for r in part]
        obs, self.reset_infos = zip(*results, strict=True)
        self._reset_seeds()
        self._reset_options()
        return np.stack(obs)

    def run(self, function: Callable[..., Any], per_process_args: Sequence[tuple]) -> list:
        """``function(envs, *args_p)`` in every process ``p`` at once, ``envs`` its matches
        in order; the results, one per process."""
        return self._everywhere("run", [(function, args) for args in per_process_args])

    def close(self) -> None:
        if self.closed:
            return
        for p in self._owing:  # what a process still owes (stopped mid-step or mid-run)
            try:
                self.remotes[p].recv()
            except (EOFError, OSError):  # a process already gone (Ctrl-C reaches it too)
                pass
        self._owing = []
        for remote in self.remotes:
            try:
                remote.send(("close", None))
            except OSError:
                pass
        for process in self.processes:
            process.join(timeout=10)
        self.closed = True

    # --- the rest of VecEnv, by env index --------------------------------------------------
    def _targets(self, indices: Any) -> dict[int, list[int]]:
        """Process -> its local indices, for ``indices`` (None: all)."""
        chosen = range(self.num_envs) if indices is None else (
            [indices] if isinstance(indices, int) else list(indices))
        targets: dict[int, list[int]] = {}
        for i in chosen:
            targets.setdefault(i // self.per_process, []).append(i % self.per_process)
        return targets

    def _ask(self, command: str, indices: Any, make_data: Callable[[list[int]], Any]) -> list:
        targets = self._targets(indices)
        self._send(command, {p: make_data(local) for p, local in targets.items()})
        by_process = dict(zip(targets, self._receive(), strict=True))
        order = range(self.num_envs) if indices is None else (
            [indices] if isinstance(indices, int) else list(indices))
        cursor = {p: 0 for p in targets}
        out = []
        for i in order:
            p = i // self.per_process
            out.append(by_process[p][cursor[p]])
            cursor[p] += 1
        return out

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return self._ask("get_attr", indices, lambda local: (attr_name, local))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        self._ask("set_attr", indices, lambda local: (attr_name, value, local))

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                   **method_kwargs: Any) -> list[Any]:
        return self._ask("env_method", indices,
                         lambda local: (method_name, method_args, method_kwargs, local))

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        chosen = range(self.num_envs) if indices is None else (
            [indices] if isinstance(indices, int) else list(indices))
        return [False for _ in chosen]  # the matches are TeamEnvs, no gymnasium wrappers

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [image for part in self._everywhere("render", [None] * len(self.remotes))
                for image in part]


__all__ = ["MatchProcesses", "end_processes"]
