"""One team learns, the other is played: the 2v2 match as a gymnasium env and an SB3 vector env.

Two layers, each with one job:

* :class:`TeamEnv` is a ``gymnasium.Env``: the learning team's two robots act
  together (observation ``(2, 49)``, action ``(2, 6)``, one row per robot, team
  frame) while a :class:`~agents.team.TeamPolicy` plays the other team. Which
  colour learns is drawn each episode (or fixed). The scalar reward is the two
  robots' mean; each robot's own reward and reward terms are in ``info``.
  It passes gymnasium's ``check_env`` and pickles, so SB3's ``SubprocVecEnv``
  can run one per core.
* :class:`SharedPolicyVecEnv` turns a vector of ``n`` :class:`TeamEnv` s into
  an SB3 ``VecEnv`` of ``2n`` robots: each robot is an independent sample
  with its own observation and reward, so one policy is shared by both robots
  (parameter sharing). Episode ends, truncation flags and terminal
  observations are split per robot the way SB3's bootstrapping expects.

PettingZoo's SB3 tutorial goes through SuperSuit's vector wrappers, which
lose infos and terminal observations across versions; this is ours, tested.

:class:`ObservationScaler` maps the env's observation into roughly [-1, 1]
(fixed, from the field's size and the observation's caps) so no running
statistics have to travel with a trained policy.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from agents.registry import SELF_PLAY, make_team  # noqa: F401 (SELF_PLAY re-exported)

# What a trained team computes at play time too, in a module that needs no SB3.
from agents.residual import (  # noqa: F401 (re-exported)
    ACTION_SIZE,
    PRIOR_FEATURES,
    PRIORS,
    RESIDUAL_SCALE,
    ROBOTS_PER_TEAM,
    ObservationScaler,
    ResidualPrior,
)
from agents.team import TeamPolicy, TeamSpec, codec_wish
from ubot_env.referee import TEAMS, other_team
from ubot_env.soccer import UbotSoccer2v2

OpponentSpec = str | TeamPolicy | Callable[[], TeamPolicy]


def _make_opponent(opponent: OpponentSpec) -> TeamPolicy:
    if isinstance(opponent, str):
        return make_team(opponent)
    if isinstance(opponent, TeamPolicy):
        return opponent
    if callable(opponent):
        made = opponent()
        if not isinstance(made, TeamPolicy):
            raise TypeError(f"the opponent factory returned {type(made).__name__}, "
                            "not a TeamPolicy (reset(spec, seed) and act(observations))")
        return made
    raise TypeError(f"opponent must be a team name or file, a TeamPolicy or a factory "
                    f"(got {type(opponent).__name__})")


class TeamEnv(gymnasium.Env):
    """The learning team's two robots against a scripted or frozen team (module docstring).

    Args:
        opponent: the other team: a name or policy file for ``make_team``
            (``"baseline"``, ``"still"``, ``"random"``, ``path.zip``), a
            ``TeamPolicy``, or a factory returning one. ``"self"``: self-play, the
            learner plays both teams: four rows, its team's two robots first, then the
            other team's (each in its own team's frame, as a team policy sees them).
        team: ``"blue"``, ``"yellow"`` or ``"random"`` (drawn each episode from
            the env's generator, so a seed replays it).
        scale_observations: pass observations through :class:`ObservationScaler`.
        prior: a residual policy's prior (``"baseline"`` or None): when given, the
            learner's action is a correction, and the robots get
            ``clip(prior action + residual_scale · action)``; the observation
            rows then end with the prior's action (``PRIOR_FEATURES`` more).
        residual_scale: per action field, how far a full correction (±1) moves the
            prior's action (default ``RESIDUAL_SCALE``).
        **env_kwargs: for ``UbotSoccer2v2`` (rules, vision, reward_weights ...).

    ``info`` holds ``team`` (the learner's colour), ``row_teams`` (each row's),
    ``agent_rewards`` (one per row), ``reward_terms`` (rows × ``len(REWARD_TERMS)``,
    unweighted), ``score`` (for, against ``team``), ``events`` and ``match_time_s``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, opponent: OpponentSpec = "baseline", team: str = "random",
                 scale_observations: bool = True, render_mode: str | None = None,
                 prior: str | None = None, residual_scale: Sequence[float] = RESIDUAL_SCALE,
                 **env_kwargs: Any) -> None:
        if prior is not None and prior not in PRIORS:
            raise ValueError(f"prior must be None or one of {PRIORS} (got {prior!r})")
        self.self_play = isinstance(opponent, str) and opponent == SELF_PLAY
        teams = 2 if self.self_play else 1
        # One prior per learning team: each proposes for its own two robots.
        self.residuals = ([ResidualPrior(prior, residual_scale) for _ in range(teams)]
                          if prior is not None else [])
        if team not in (*TEAMS, "random"):
            raise ValueError(f"team must be 'blue', 'yellow' or 'random' (got {team!r})")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array' (got {render_mode!r})")
        self.match = UbotSoccer2v2(render_mode=render_mode, **env_kwargs)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.match.metadata["render_fps"]}
        self.team_choice = team
        self.opponent = None if self.self_play else _make_opponent(opponent)
        self._next_opponent: TeamPolicy | None = None
        self.scaler = ObservationScaler(self.match.field) if scale_observations else None
        space = self.match.observation_space("blue_0")
        low, high = space.low, space.high
        if self.scaler is not None:
            low, high = self.scaler(low), self.scaler(high)
        if self.residuals:
            low = np.concatenate([low, -np.ones(PRIOR_FEATURES, np.float32)])
            high = np.concatenate([high, np.ones(PRIOR_FEATURES, np.float32)])
        rows = ROBOTS_PER_TEAM * teams
        self.observation_space = gymnasium.spaces.Box(
            np.tile(low, (rows, 1)), np.tile(high, (rows, 1)), dtype=np.float32)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (rows, ACTION_SIZE),
                                                 dtype=np.float32)
        self._set_team(TEAMS[0])
        # how the learner's actions are read (env_kwargs'); the opponent's, its own way
        codec = self.match.codec_of(TEAMS[0])
        self._learner_codec = (codec.relative, codec.reach or 1.0)
        self._observations: dict[str, np.ndarray] = {}

    # --- the learning team's view ----------------------------------------------------------
    def _set_team(self, team: str) -> None:
        """The learner plays ``team``; the names every step reads, worked out once."""
        self.team = team
        self._agents = (f"{team}_0", f"{team}_1")
        opponent = other_team(team)
        learning = (team, opponent) if self.self_play else (team,)
        self._rows = tuple(f"{t}_{k}" for t in learning for k in range(ROBOTS_PER_TEAM))
        self._row_teams = [a.rsplit("_", 1)[0] for a in self._rows]
        self._opponent_agents = (f"{opponent}_0", f"{opponent}_1")

    @property
    def agents(self) -> tuple[str, str]:
        return self._agents

    @property
    def opponent_team(self) -> str:
        return other_team(self.team)

    @property
    def learning_teams(self) -> tuple[str, ...]:
        return (self.team, self.opponent_team) if self.self_play else (self.team,)

    @property
    def rows(self) -> tuple[str, ...]:
        """The agent of each observation and action row."""
        return self._rows

    def _own(self, observations: dict[str, np.ndarray]) -> np.ndarray:
        rows = self._rows
        obs = np.array([observations[a] for a in rows])  # np.stack, without its wrapper
        obs = self.scaler(obs) if self.scaler is not None else obs.astype(np.float32)
        if self.residuals:
            proposals = [prior.propose({a: o for a, o in observations.items()
                                        if a.startswith(team)})
                         for team, prior in zip(self.learning_teams, self.residuals,
                                                strict=True)]
            obs = ResidualPrior.features(obs, np.concatenate(proposals))
        return obs

    def set_opponent(self, opponent: OpponentSpec) -> None:
        """Play the next episodes against another team (a league update); it takes over at
        the next reset."""
        if self.self_play:
            raise ValueError("set_opponent: this TeamEnv plays itself (opponent='self')")
        self._next_opponent = _make_opponent(opponent)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self._next_opponent is not None:
            self.opponent, self._next_opponent = self._next_opponent, None
        observations, infos = self.match.reset(seed=seed, options=options)
        self.np_random = self.match.np_random  # the match owns the one generator
        if self.team_choice == "random":
            self._set_team(TEAMS[int(self.np_random.integers(2))])
        else:
            self._set_team(self.team_choice)
        opponent_seed = int(self.np_random.integers(2**31))
        for team in self.learning_teams:
            self.match.set_codec(team, *self._learner_codec)
        if self.opponent is not None:
            self.match.set_codec(self.opponent_team, *codec_wish(self.opponent))
            self.opponent.reset(TeamSpec.of(self.match, self.opponent_team), opponent_seed)
        if self.residuals:
            self.residuals[0].reset(TeamSpec.of(self.match, self.team),
                                    int(self.np_random.integers(2**31)))
        if self.self_play and self.residuals:  # the other team's prior takes the opponent's seed
            self.residuals[1].reset(TeamSpec.of(self.match, self.opponent_team), opponent_seed)
        self._observations = observations
        info = self._info(infos, np.zeros(len(self.rows)))
        return self._own(observations), info

    def step(self, action: Any):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self.action_space.shape:
            raise ValueError(f"TeamEnv action must have shape {self.action_space.shape} "
                             f"(one row per robot of {', '.join(self.learning_teams)}), "
                             f"got {action.shape}")
        actions: dict[str, Any] = {}
        if self.opponent is not None:
            observations = self._observations
            theirs = {a: observations[a] for a in self._opponent_agents if a in observations}
            actions.update(self.opponent.act(theirs))
            if not actions.keys() <= theirs.keys():
                strays = set(actions) - set(theirs)
                raise ValueError(f"the opponent {type(self.opponent).__name__} returned "
                                 f"actions for agents not its own: {sorted(strays)}")
        if self.residuals:
            action = np.concatenate([
                prior.apply(action[k * ROBOTS_PER_TEAM:(k + 1) * ROBOTS_PER_TEAM])
                for k, prior in enumerate(self.residuals)])
        rows = self._rows
        for row, agent in enumerate(rows):
            actions[agent] = action[row]
        observations, rewards, terminated, truncated, infos = self.match.step(actions)
        self._observations = observations
        me = self._agents
        agent_rewards = np.array([rewards[a] for a in rows])
        info = self._info(infos, agent_rewards)
        # The learner's team's mean (in self-play the other team's rows have their own),
        # summed from 0.0 in order as numpy does for so few rows, without its overhead
        team_rewards = agent_rewards[:ROBOTS_PER_TEAM].tolist()
        reward = sum(team_rewards, 0.0) / len(team_rewards)
        return (self._own(observations), reward,
                bool(terminated[me[0]]), bool(truncated[me[0]]), info)

    def _info(self, infos: dict, agent_rewards: np.ndarray) -> dict:
        # the match's terms come keyed in REWARD_TERMS' order (its reward sums' rows)
        terms = np.array([list(infos[a]["reward_terms"].values()) for a in self._rows])
        mine = infos[self._agents[0]]
        blue, yellow = mine["score"]
        score = (blue, yellow) if self.team == "blue" else (yellow, blue)
        return {"team": self.team, "row_teams": list(self._row_teams),
                "agent_rewards": agent_rewards, "reward_terms": terms, "score": score,
                "events": mine["events"], "match_time_s": mine["match_time_s"]}

    def current_observation(self) -> np.ndarray:
        """The observation the learner's rows have now (what the last reset or step gave)."""
        return self._own(self._observations)

    def run(self, function: Callable[..., Any], *args: Any) -> Any:
        """``function(self, *args)`` here, in the match's own process (a vector env's
        ``env_method("run", ...)``): how ``agents.worker_rollouts`` plays a whole rollout
        where the match is."""
        return function(self, *args)

    def render(self):
        return self.match.render_frame() if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        self.match.close()


class SharedPolicyVecEnv(VecEnv):
    """``n`` :class:`TeamEnv` s (any SB3 ``VecEnv`` of them) as ``R·n`` single robots:
    ``R`` = 2 learning robots per match, or 4 in self-play (``robots_per_env``).

    Robot ``R·k + r`` is row ``r`` of env ``k``. Rewards are each robot's own;
    ``dones`` are shared by a match's robots; ``infos`` are per robot with
    its own ``team``, ``reward_terms`` row and ``terminal_observation``, its team's
    ``score`` (for, against) and ``TimeLimit.truncated``. ``env_method``/``get_attr``
    with robot indices reach the robot's ``TeamEnv``.
    """

    def __init__(self, venv: VecEnv) -> None:
        obs_space, act_space = venv.observation_space, venv.action_space
        rows = obs_space.shape[0] if len(obs_space.shape) == 2 else 0
        if rows not in (ROBOTS_PER_TEAM, 2 * ROBOTS_PER_TEAM) or act_space.shape != (
                rows, ACTION_SIZE):
            raise ValueError(f"SharedPolicyVecEnv needs TeamEnvs (observation (2, n) or, in "
                             f"self-play, (4, n); action (rows, {ACTION_SIZE})); got "
                             f"{obs_space.shape} and {act_space.shape}")
        self.robots_per_env = rows
        self.features = obs_space.shape[1]
        self.venv = venv
        single_obs = gymnasium.spaces.Box(obs_space.low[0], obs_space.high[0], dtype=np.float32)
        single_act = gymnasium.spaces.Box(act_space.low[0], act_space.high[0], dtype=np.float32)
        super().__init__(venv.num_envs * rows, single_obs, single_act)

    def _split(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(obs, np.float32).reshape(self.num_envs, self.features)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.reset_infos = [dict(info) for info in self.venv.reset_infos
                            for _ in range(self.robots_per_env)]
        return self._split(obs)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        self.venv.step_async(actions.reshape(self.venv.num_envs, self.robots_per_env,
                                             ACTION_SIZE))

    def step_wait(self):
        obs, _, dones, infos = self.venv.step_wait()
        rewards = np.empty(self.num_envs, np.float32)
        robot_infos: list[dict] = []
        per_env = self.robots_per_env
        for k, info in enumerate(infos):
            for r in range(per_env):
                rewards[k * per_env + r] = info["agent_rewards"][r]
                mine = robot_info(info, r)
                for key in ("TimeLimit.truncated", "episode"):
                    if key in info:
                        mine[key] = info[key]
                if "terminal_observation" in info:
                    mine["terminal_observation"] = np.asarray(
                        info["terminal_observation"], np.float32)[r]
                robot_infos.append(mine)
        self.reset_infos = [dict(info) for info in self.venv.reset_infos
                            for _ in range(per_env)]
        return self._split(obs), rewards, np.repeat(dones, per_env), robot_infos

    # --- the rest of VecEnv: delegate, with robot indices mapped to env indices -------------
    # Every VecEnv method reaches the matches: a call for some robots runs once in each of
    # their matches, and what it returns is given back once per robot asked for.
    def _robots(self, indices) -> list[int]:
        robots = list(range(self.num_envs)) if indices is None else (
            [indices] if isinstance(indices, int) else list(indices))
        for i in robots:
            if not 0 <= i < self.num_envs:
                raise IndexError(f"SharedPolicyVecEnv: robot index {i} is outside "
                                 f"0..{self.num_envs - 1}")
        return robots

    def _env_indices(self, indices) -> list[int]:
        return sorted({i // self.robots_per_env for i in self._robots(indices)})

    def _per_robot(self, indices, per_env: Sequence[Any]) -> list[Any]:
        by_env = dict(zip(self._env_indices(indices), per_env, strict=True))
        return [by_env[i // self.robots_per_env] for i in self._robots(indices)]

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return self._per_robot(indices, self.venv.get_attr(attr_name,
                                                           self._env_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        self.venv.set_attr(attr_name, value, self._env_indices(indices))

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        returned = self.venv.env_method(method_name, *method_args,
                                        indices=self._env_indices(indices), **method_kwargs)
        return self._per_robot(indices, returned)

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return self._per_robot(indices, self.venv.env_is_wrapped(
            wrapper_class, self._env_indices(indices)))

    def get_images(self) -> Sequence[np.ndarray | None]:
        return self.venv.get_images()  # one per match: its robots share the picture

    def seed(self, seed: int | None = None):
        """Seeds the matches (``seed + k`` for match ``k``) at the next reset."""
        return self.venv.seed(seed)

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """Reset options for the next reset: one dict for every match, or one per robot (the
        robots of a match must agree: they share it)."""
        if options is None or isinstance(options, dict):
            self.venv.set_options(options)
            return
        options = list(options)
        if len(options) != self.num_envs:
            raise ValueError(f"SharedPolicyVecEnv.set_options: {len(options)} options for "
                             f"{self.num_envs} robots")
        per = self.robots_per_env
        per_env = [options[k * per] for k in range(self.venv.num_envs)]
        for k, chosen in enumerate(per_env):
            if any(options[k * per + r] != chosen for r in range(per)):
                raise ValueError(f"SharedPolicyVecEnv.set_options: the robots of match {k} "
                                 f"(indices {k * per}..{k * per + per - 1}) share one reset "
                                 f"and need the same options")
        self.venv.set_options(per_env)


def robot_info(info: dict, r: int) -> dict:
    """Row ``r``'s own info from a TeamEnv step's ``info``: its team, that team's score (for,
    against), its reward terms, the match time and its row."""
    team = info["row_teams"][r] if "row_teams" in info else info["team"]
    score = info["score"] if team == info["team"] else info["score"][::-1]
    return {"team": team, "score": tuple(score), "reward_terms": info["reward_terms"][r],
            "match_time_s": info["match_time_s"], "robot": r}


def make_team_vec_env(n_envs: int, opponent: OpponentSpec = "baseline", seed: int = 0,
                      subprocess: bool = True, start_method: str = "forkserver",
                      processes: int | None = None, **env_kwargs: Any) -> SharedPolicyVecEnv:
    """``n_envs`` matches (one process each when ``subprocess``, or ``processes`` processes
    of ``n_envs / processes`` matches each, ``agents.match_processes``), ``2 · n_envs``
    robots (``4 · n_envs`` with ``opponent="self"``)."""
    if not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"n_envs must be a positive integer (got {n_envs!r})")

    def make() -> TeamEnv:
        _one_thread()
        return TeamEnv(opponent=opponent, **env_kwargs)

    if subprocess and processes not in (None, n_envs):
        from agents.match_processes import MatchProcesses

        venv: VecEnv = MatchProcesses(make, n_envs, processes, start_method=start_method)
    else:
        fns = [make] * n_envs
        venv = (SubprocVecEnv(fns, start_method=start_method) if subprocess
                else DummyVecEnv(fns))
    venv.seed(seed)
    return SharedPolicyVecEnv(venv)


def _one_thread() -> None:
    """A worker process uses one core: neither torch (if a frozen policy plays) nor numpy's
    BLAS (the rollout workers' numpy policy, ``agents.numpy_policy``) may spread. OpenBLAS
    starts a thread per core for a matrix product of eight rows, and its threads spin while
    they wait: two match processes of two self-play matches each, whose products spread over
    both cores, collected 3.5× slower (1,901 against 6,616 robot-decisions/s, this 2-core
    machine)."""
    import os

    from threadpoolctl import threadpool_limits

    threadpool_limits(1)  # every BLAS and OpenMP pool loaded so far (numpy's, torch's)
    for variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[variable] = "1"  # and those loaded later (scipy's OpenBLAS) read these
    try:
        import torch
    except ImportError:  # pragma: no cover - torch comes with the train extra
        return
    torch.set_num_threads(1)
