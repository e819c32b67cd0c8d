"""``UbotSoccer2v2``: two U-bots a side, each with its own firmware, radio and the shared vision.

``parallel_env(**kwargs)`` builds the native PettingZoo ``ParallelEnv``;
``env(**kwargs)`` its AEC form (PettingZoo's converter).
"""

from __future__ import annotations

import numbers
import os
import pickle
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from controllers import FirmwareConfig
from controllers.param_checks import ParameterError
from teamserver.observation import (
    ACTION_FIELDS,
    ACTION_SIZE,
    ActionCodec,
    TeamCommand,
    observation_bounds,
    observation_table,
)
from teamserver.state import TeamServerState
from ubot_env.arena import Arena
from ubot_env.bluetooth_link import LinkParams
from ubot_env.infos import INFO_FORMATS, flat_info
from ubot_env.params import FieldParams, RobotParams, WorldParams
from ubot_env.referee import (
    TEAM_SIGN,
    TEAMS,
    MatchEvent,
    MatchRules,
    Referee,
    check_placement,
)
from ubot_env.render import BLUE, YELLOW, FieldRenderer, Ghost
from ubot_env.reward_sums import RewardAccumulator
from ubot_env.rewards import REWARD_TERMS, RewardWeights
from ubot_env.vision import VisionProfile
from ubot_env.world import WorldState

AGENTS = ("blue_0", "blue_1", "yellow_0", "yellow_1")
STATE_FIELDS_PER_ROBOT = ("x", "y", "cos", "sin", "vx", "vy", "omega")


class UbotSoccer2v2(ParallelEnv):
    """A 2v2 U-bot match; each agent is the team server's voice for one robot.

    ## Description
    Four U-bots (``blue_0, blue_1, yellow_0, yellow_1``) on the SSL 2013 field.
    Each runs the paper's firmware unchanged (six-PID cascade, dead reckoning
    fused with late vision, 20 ms scheduler) behind its own simulated Bluetooth
    link; a shared vision server delivers noisy frames late (``vision``:
    ``"ssl"`` 35–45 ms by default, ``"lab"`` the paper's 0.5–1 s). An agent's
    action becomes the paper's command packets, sent at ``command_rate`` (60/s)
    with the newest vision pose and its age; what comes back is status packets.
    Blue attacks +x. Everything an agent sees or says is in its **team frame**,
    in which its team attacks +x (yellow's is the world turned by π).

    ## Action space
    ``Box(-1, 1, (6,), float32)`` per agent, what a team server sends a robot:

    {action_table}

    A decision lasts ``decision_ticks`` 20 ms ticks (default 5: 10 decisions/s;
    commands still go out at 60/s, each with fresh vision). Any real numbers are
    taken (float, int or bool, array or sequence; read as float64); finite values
    outside [−1, 1] are clipped, however large. A NaN or ±inf (``ValueError``
    naming the agent and the field), a wrong shape (nested lists, 0-d arrays),
    complex, text, dates, ``None`` or other objects, or an unknown agent raise
    ``ValueError`` naming the agent; a rejected ``step`` applies no agent's action
    and leaves the world as it was. An agent left out of the actions dict keeps
    its last target (a robot with no command holds its pose, as in the paper).
    ``relative_targets=True`` reads x, y, θ as offsets (±``relative_reach`` m,
    ±π) from the robot's own pose in its last status packet. Either may be given
    per team (``{"blue": True, "yellow": False}``), for a match of two policies
    that read their actions differently; ``codec_of(team)`` says how a team's are
    read and ``set_codec`` changes it between matches. Kick semantics:
    "now" asks for one kick per decision (a kick still in flight is not
    repeated); "on_ball" arms the kicker, and the team server re-arms it after
    each time the robot had the ball; the kicker needs 0.5 s to recharge.
    :meth:`encode_action` builds an action from SI values.

    ## Observation space
    ``Box((49,), float32)`` per agent, built only from what a team server has:
    its two robots' status packets, the shared vision frames (latest detection
    of every robot and of the ball, velocities fitted over the last 150 ms of
    frames, each with its age), score, clock and the referee's last restart.
    Team frame. An object not yet seen (or not since a kick-off) reads as zeros
    with age 5 s.

    {observation_table}

    ``state()`` gives the full truth (world frame) for centralised critics:
    per robot x, y, cos θ, sin θ, vx, vy, ω; the ball's x, y, vx, vy; score
    (blue, yellow); fraction of time left. ``truth()`` gives a ``WorldState``.

    ## Rewards
    Weighted named terms (``RewardWeights``): ``goal`` (±1 per goal for /
    against), ``ball_progress`` (m the ball moved toward the opponent goal),
    ``robot_to_ball`` (m this robot came closer to the ball), ``possession``
    (s with the ball in the mouth), ``energy`` (−mean duty² · s). Each term's
    unweighted value is in ``info[agent]["reward_terms"]``.

    ## Starting state and match rules
    See ``ubot_env.referee``: kick-off formation (the kicking team's first robot
    behind the ball; ``first_kickoff`` random by default), goal = whole ball past
    the goal line between the posts, then kick-off by the team that conceded;
    a ball out is put back 0.15 m inside where it left, clear of robots; a ball
    stuck within 0.1 m for 10 s is dropped on the halfway line. Robots placed
    for a kick-off reboot knowing their pose; vision restarts. ``reset`` and each
    kick-off run ``warmup_ticks`` (100 ms, the match clock stopped) so every
    robot has reported its status before play goes on.
    ``reset(options={"poses": [4 world poses], "ball": (x, y) or (x, y, vx, vy),
    "boot_offsets_ms": [4 ints]})`` starts from a given placement (and robot
    power-up phases) instead; an unknown key, a robot or the ball not wholly inside the
    walls, or two robots overlapping raise ``ParameterError``, naming it.

    ## Episode end
    ``terminated`` when the match ends by rule: a goal, if
    ``rules.goal_ends_episode`` (default: no, play goes on from a kick-off),
    or a team reaching ``rules.goal_limit``. ``truncated`` when
    ``rules.duration_s`` (120 s) of match time have passed. All four agents
    end together. ``info[agent]`` also holds ``events`` (this step's
    ``MatchEvent``s), ``score`` and ``match_time_s``.

    ## Infos and copies
    ``info_format="flat"`` gives each agent's info as one finite number per key at a fixed
    key set (``ubot_env.infos.FLAT_INFO_KEYS``: ``reward_<term>``, ``score_blue``,
    ``score_yellow``, ``match_time_s``, ``events_<kind>`` counts), what TorchRL and SuperSuit
    take; the rich infos of the last ``reset``/``step`` stay in ``rich_infos`` either way.
    The env pickles and deep-copies, and the copy continues bit for bit as the original
    does from then on (see ``World.__getstate__``); listeners travel with it, so they must
    pickle too.

    ## Arguments
    ``render_mode`` (None, "human", "rgb_array"), ``rules`` (``MatchRules``),
    ``reward_weights``, ``decision_ticks``, ``vision`` (profile name or
    ``VisionProfile``), ``relative_targets``, ``relative_reach``,
    ``command_rate``, ``dribbler_level`` (digit 1..9 for "on"), ``robots``
    (four ``RobotParams`` or robot files, or one of either for all four: a robot file is a
    ``robot.json`` that ``ubot_cli.calibrate`` writes), ``world``, ``link``, ``firmware``,
    ``warmup_ticks``, ``pixels_per_metre`` (rendering), ``info_format`` ("rich" or
    "flat").

    ## Version history
    * v0: first release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "name": "ubot_soccer_2v2_v0",
                "render_fps": 10, "is_parallelizable": True}

    def __init__(self, render_mode: str | None = None, *, rules: MatchRules | None = None,
                 reward_weights: RewardWeights | None = None, decision_ticks: int = 5,
                 vision: str | VisionProfile = "ssl",
                 relative_targets: bool | Mapping[str, bool] = False,
                 relative_reach: float | Mapping[str, float] = 1.0, command_rate: int = 60,
                 dribbler_level: int = 9,
                 robots: Sequence[RobotParams | str | os.PathLike] | RobotParams | str |
                 os.PathLike | None = None, world: WorldParams | None = None,
                 link: LinkParams | None = None,
                 firmware: FirmwareConfig | Sequence[FirmwareConfig] | None = None,
                 warmup_ticks: int = 5, pixels_per_metre: float = 100.0,
                 info_format: str = "rich") -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ParameterError(f"render_mode must be None or one of "
                                 f"{self.metadata['render_modes']} (got {render_mode!r})")
        for name, value, low in (("decision_ticks", decision_ticks, 1),
                                 ("warmup_ticks", warmup_ticks, 0)):
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ParameterError(f"UbotSoccer2v2 {name} must be an integer >= {low} "
                                     f"(got {value!r})")
        if not isinstance(dribbler_level, int) or not 1 <= dribbler_level <= 9:
            raise ParameterError(f"UbotSoccer2v2 dribbler_level must be 1..9 (got "
                                 f"{dribbler_level!r})")
        if not isinstance(pixels_per_metre, numbers.Real) or isinstance(pixels_per_metre, bool) \
                or not 0 < pixels_per_metre < float("inf"):
            raise ParameterError(f"UbotSoccer2v2 pixels_per_metre must be a finite number > 0 "
                                 f"(got {pixels_per_metre!r})")
        if info_format not in INFO_FORMATS:
            raise ParameterError(f"UbotSoccer2v2 info_format must be one of {INFO_FORMATS} "
                                 f"(got {info_format!r})")
        from ubot_env.sysid.robot_file import robots_of

        robots = robots_of(robots if robots is not None else RobotParams(), 4)
        self.render_mode = render_mode
        self.rules = rules if rules is not None else MatchRules()
        self.reward_weights = reward_weights if reward_weights is not None else RewardWeights()
        self.decision_ticks = decision_ticks
        self.warmup_ticks = warmup_ticks
        self.dribbler_level = dribbler_level
        self.pixels_per_metre = pixels_per_metre
        self.info_format = info_format
        self.rich_infos: dict[str, dict] = {}  # the last reset's or step's, in either format
        self._arena_args = dict(robots=robots, world=world, vision=vision, link=link,
                                firmware=firmware, command_rate=command_rate, known_start=True)
        # Observers, never consulted by the env itself: each new ``Arena`` (one per reset,
        # before anything in it has run) goes to ``arena_listeners`` (a recorder wraps its
        # link ends there), and every 20 ms tick of ``step``, before the referee looks, calls
        # each of ``tick_listeners`` with the env (a soak's per-tick checks).
        self.arena_listeners: list[Callable[[Arena], None]] = []
        self.tick_listeners: list[Callable[[UbotSoccer2v2], None]] = []
        self.arena = self._new_arena()
        world_ = self.arena.world
        self.field: FieldParams = world_.params.field
        self.tick_ms = world_.params.timing.tick_ms
        self._substeps_per_tick = world_.substeps_per_tick
        self.decision_ms = decision_ticks * self.tick_ms
        self.metadata = {**self.metadata, "render_fps": 1000.0 / self.decision_ms}
        self._robot_radii = tuple(rp.radius for rp in robots)
        self._ball_radius = world_.params.ball.radius
        self.referee = Referee(self.rules, self.field, world_.params.ball.radius,
                               max(rp.radius for rp in robots), self.tick_ms)
        # The team servers of both teams: one bookkeeping for all four agents, the very
        # one a field team server keeps for its two (teamserver.state).
        self.team_server = TeamServerState(AGENTS, self.field, relative_targets,
                                           relative_reach, dribbler_level)
        self.team_server.attach(dict(zip(AGENTS, self.arena.clients, strict=True)))
        self.tracker = self.team_server.tracker

        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._index = {agent: i for i, agent in enumerate(AGENTS)}
        self._team = [agent.split("_")[0] for agent in AGENTS]
        self._sign = np.array([TEAM_SIGN[t] for t in self._team])
        low, high = observation_bounds(self.field)
        self._observation_space = gymnasium.spaces.Box(low, high, dtype=np.float32)
        self._action_space = gymnasium.spaces.Box(-1.0, 1.0, (ACTION_SIZE,), dtype=np.float32)
        self.state_space = self._make_state_space()
        self._rewards = RewardAccumulator(self.reward_weights, self._sign)
        self._viewer = None
        self._renderer: FieldRenderer | None = None
        self.np_random: np.random.Generator | None = None
        self.np_random_seed: int | None = None
        self._match_ticks = 0
        self._restart_ms = 0
        self._match_start_ms = 0

    def __deepcopy__(self, memo: dict) -> UbotSoccer2v2:
        # A pickle round trip: copy.deepcopy takes bound methods of compiled (mypyc) objects
        # for builtins and keeps them, so a deep copy's arena would tick the original's
        # firmware; pickle rebinds them to the copies.
        return pickle.loads(pickle.dumps(self, protocol=pickle.HIGHEST_PROTOCOL))  # noqa: S301

    # --- spaces ----------------------------------------------------------------------------
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """The same space object for every agent (so seeding it works as users expect)."""
        self._check_agent(agent)
        return self._observation_space

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        self._check_agent(agent)
        return self._action_space

    def _make_state_space(self) -> gymnasium.spaces.Box:
        f = self.field
        robot_low = [-f.wall_half_length, -f.wall_half_width, -1, -1, -5, -5, -50]
        ball_low = [-f.wall_half_length, -f.wall_half_width, -10, -10]
        low = np.array(robot_low * 4 + ball_low + [0, 0, 0], dtype=np.float32)
        high = -low
        high[-3:] = (99, 99, 1)
        return gymnasium.spaces.Box(low, high, dtype=np.float32)

    def _check_agent(self, agent: Any) -> None:
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; the agents are {', '.join(AGENTS)}")

    # --- episode ---------------------------------------------------------------------------
    def _new_arena(self) -> Arena:
        # A fresh world each episode: pymunk's contact caches, the encoders' phase and the
        # clock would otherwise carry one episode into the next, and a seed must replay.
        arena = Arena(**self._arena_args)
        arena.frame_listeners.append(self._on_frame)
        for listener in self.arena_listeners:
            listener(arena)
        return arena

    def reset(self, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        if seed is not None or self.np_random is None:
            self.np_random, self.np_random_seed = seeding.np_random(seed)
        rng = self.np_random
        self.agents = []  # until this reset has succeeded: a failed one leaves no episode
        poses, ball, boot_offsets_ms = check_placement(
            options, self.field, self._robot_radii, self._ball_radius, AGENTS)
        event = self.referee.start(rng)
        if poses is None:
            poses = self.referee.formation(rng)
        self.arena = self._new_arena()
        self.arena.reset(poses=poses, ball=ball[:2], rng=rng, boot_offsets_ms=boot_offsets_ms)
        if len(ball) == 4:
            self.arena.world.set_ball(*ball)
        self._restart_team_servers()
        self.arena.step(self.warmup_ticks * self._substeps_per_tick)
        self._match_start_ms = self.arena.time_ms
        self._match_ticks = 0
        self._restart_ms = 0
        self.agents = list(AGENTS)
        obs = self._observations()
        infos = {agent: {"reward_terms": dict.fromkeys(REWARD_TERMS, 0.0), "events": [event],
                         "score": (0, 0), "match_time_s": 0.0} for agent in AGENTS}
        return obs, self._format_infos(infos)

    def _format_infos(self, infos: dict[str, dict]) -> dict[str, dict]:
        self.rich_infos = infos
        if self.info_format == "flat":
            return {agent: flat_info(info) for agent, info in infos.items()}
        return infos

    def _on_frame(self, frame) -> None:
        self.team_server.on_frame(frame)

    def _restart_team_servers(self) -> None:
        self.team_server.attach(dict(zip(AGENTS, self.arena.clients, strict=True)))

    # --- stepping --------------------------------------------------------------------------
    def step(self, actions: Mapping[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called with no live agents: the episode has ended "
                               "(or reset() was never called); call reset() first")
        if not isinstance(actions, Mapping):
            raise TypeError(f"actions must be a dict of agent -> action (got "
                            f"{type(actions).__name__})")
        for agent in actions:
            self._check_agent(agent)
            if agent not in self.agents:
                raise ValueError(f"{agent}: not a live agent this step")
        team_server = self.team_server
        checked = team_server.check_actions(actions)
        for agent, action in checked.items():
            team_server.apply(agent, action)

        arena, world, referee, acc = self.arena, self.arena.world, self.referee, self._rewards
        tick_listeners = self.tick_listeners
        tick_s = self.tick_ms / 1000.0
        events: list[MatchEvent] = []
        terminated = truncated = False
        ball = world.ball_xy()
        poses = world.robot_poses()
        acc.begin(ball, poses)
        for _ in range(self.decision_ticks):
            arena.step(self._substeps_per_tick)
            self._match_ticks += 1
            for listener in tick_listeners:
                listener(self)
            team_server.note_statuses()
            acc.tick(world.ball_sensors(), world.duties, tick_s)
            ball = world.ball_xy()
            poses = world.robot_poses()
            event = referee.check(self._match_ticks * self.tick_ms, ball, poses)
            if event is not None:
                events.append(event)
                acc.close(ball, poses)
                if event.kind == "goal":
                    acc.goal(TEAM_SIGN[event.team])
                    if referee.ended:
                        terminated = True
                        break
                    events.append(referee.events[-1])  # the kick-off that follows
                    self.arena.reset(poses=referee.formation(self.np_random), ball=(0.0, 0.0),
                                     rng=self.np_random)
                    self._restart_team_servers()
                    # The clock stops while the robots reboot and report, as at reset.
                    arena.step(self.warmup_ticks * self._substeps_per_tick)
                else:
                    world.set_ball(*event.ball_to)
                self._restart_ms = self._match_ticks * self.tick_ms
                ball = world.ball_xy()
                poses = world.robot_poses()
                acc.anchor(ball, poses)
            if referee.time_up(self._match_ticks):
                truncated = True
                break
        acc.close(ball, poses)

        obs = self._observations()
        rewards = acc.rewards()
        terms = acc.term_dicts()
        score = (referee.score.blue, referee.score.yellow)
        match_s = self._match_ticks * self.tick_ms / 1000.0
        agents = self.agents
        rew = {a: float(rewards[self._index[a]]) for a in agents}
        infos = {a: {"reward_terms": terms[self._index[a]], "events": events, "score": score,
                     "match_time_s": match_s} for a in agents}
        terms_ = dict.fromkeys(agents, terminated)
        truncs = dict.fromkeys(agents, truncated)
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rew, terms_, truncs, self._format_infos(infos)

    # --- what agents see -------------------------------------------------------------------
    def _observations(self) -> dict[str, np.ndarray]:
        score = self.referee.score
        since = (self._match_ticks * self.tick_ms - self._restart_ms) / 1000.0
        return self.team_server.observations(self.arena.time_ms, (score.blue, score.yellow),
                                             self.time_left, since, self.agents)

    @property
    def time_left(self) -> float:
        """Fraction of the match's time still to play."""
        return max(0.0, 1.0 - self._match_ticks / self.referee.duration_ticks)

    @property
    def codec(self) -> ActionCodec:
        """How every agent's actions are read; a ValueError where the teams read them
        differently (``relative_targets`` per team): then ask :meth:`codec_of`."""
        return self.team_server.codec

    def codec_of(self, team: str) -> ActionCodec:
        """How ``team``'s actions are read (absolute or relative targets, their reach)."""
        return self.team_server.codec_of(team)

    def set_codec(self, team: str, relative_targets: bool, relative_reach: float = 1.0) -> None:
        """Read ``team``'s actions so from the next decision on (as between matches, when
        another policy plays the team); raises on a bad value, changing nothing."""
        if not isinstance(relative_targets, bool):
            raise ParameterError(f"UbotSoccer2v2 relative_targets must be true or false "
                                 f"(got {relative_targets!r})")
        self.team_server.set_codec(team, ActionCodec(self.field, relative_targets,
                                                     relative_reach))

    def encode_action(self, agent: str, x: float, y: float, theta: float, kick: str = "none",
                      kick_force: int = 9, dribbler: bool = False) -> np.ndarray:
        """The action for a target (team frame, m and rad; offsets with relative targets)."""
        self._check_agent(agent)
        codec = self.codec_of(agent.split("_")[0])
        return codec.encode(TeamCommand(x, y, theta, kick, kick_force, dribbler))

    # --- the truth -------------------------------------------------------------------------
    def state(self) -> np.ndarray:
        world = self.arena.world
        poses = world.robot_poses()
        rows = []
        for i in range(4):
            x, y, theta = poses[i]
            vx, vy, w = world.robot_velocity(i)
            rows += [x, y, np.cos(theta), np.sin(theta), vx, vy, w]
        score = self.referee.score
        rows += [*world.ball_state(), score.blue, score.yellow, self.time_left]
        s = np.asarray(rows, dtype=np.float32)
        return np.clip(s, self.state_space.low, self.state_space.high)

    def truth(self) -> WorldState:
        return self.arena.world.state()

    @property
    def score(self) -> tuple[int, int]:
        """(blue, yellow)."""
        return self.referee.score.blue, self.referee.score.yellow

    # --- pictures --------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; pass render_mode="
                                  "'rgb_array' or 'human' to UbotSoccer2v2")
            return None
        frame = self.render_frame()
        if self.render_mode == "human":
            if self._viewer is None:
                from ubot_env.viewer import PygameViewer

                self._viewer = PygameViewer("ubot-soccer 2v2", self.metadata["render_fps"])
            self._viewer.show(frame)
            return None
        return frame

    def render_frame(self, caption: str | None = None) -> np.ndarray:
        """The field now as an RGB array: robots with ids, ball, targets, vision ghosts."""
        if self._renderer is None:
            world = self.arena.world
            self._renderer = FieldRenderer(self.field, world.params.ball, world.robot_params,
                                           pixels_per_metre=self.pixels_per_metre,
                                           colours=[BLUE, BLUE, YELLOW, YELLOW],
                                           labels=list(AGENTS))
        tracker = self.tracker
        ghosts = [Ghost(*t.pose) for t in tracker.robots if t.pose is not None]
        if tracker.ball.pose is not None:
            ghosts.append(Ghost(*tracker.ball.pose))
        if caption is None:
            blue, yellow = self.score
            caption = (f"blue {blue} : {yellow} yellow    "
                       f"{self._match_ticks * self.tick_ms / 1000.0:5.1f} s")
        return self._renderer.draw(self.arena.world.state(),
                                   targets=[c.target for c in self.arena.clients],
                                   ghosts=ghosts, caption=caption)

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


def _format_doc() -> None:
    table = ["| index | name | meaning |", "    | --- | --- | --- |"]
    for k, (name, meaning) in enumerate(ACTION_FIELDS):
        table.append(f"    | {k} | `{name}` | {meaning} |")
    obs = observation_table(FieldParams()).replace("\n", "\n    ")
    UbotSoccer2v2.__doc__ = (UbotSoccer2v2.__doc__
                             .replace("{action_table}", "\n".join(table))
                             .replace("{observation_table}", obs))


_format_doc()


def parallel_env(**kwargs: Any) -> UbotSoccer2v2:
    """The native ``ParallelEnv`` (PettingZoo convention)."""
    return UbotSoccer2v2(**kwargs)


def env(**kwargs: Any):
    """The AEC form, by PettingZoo's own converter."""
    return parallel_to_aec(UbotSoccer2v2(**kwargs))


__all__ = ["AGENTS", "TEAMS", "UbotSoccer2v2", "env", "parallel_env"]
