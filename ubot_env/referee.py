"""The match's rules and its referee: kick-offs, goals, balls out of play, stuck balls, the clock.

The rules are small and written down here so that every restart can be
predicted (the 2v2 env's docstring repeats them):

- **Teams and frames.** Blue attacks +x, yellow attacks −x. Each team sees the
  field in its own frame, in which it attacks +x: the blue frame is the world
  frame, the yellow frame is the world turned by π about the centre spot
  (a rotation, not a reflection: the omni-wheel layout has a handedness).
- **Kick-off.** At the start and after every goal, all robots are placed in
  their formation (team frame, own half) and the ball on the centre spot; the
  kicking team's first robot stands just behind it, the other team stays
  outside the centre circle. The first kick-off goes to ``first_kickoff``;
  after a goal the team that conceded kicks off. Robots placed by the referee
  reboot knowing where they stand, as robots put down by hand and switched on.
- **Goal.** The whole ball past the goal line between the posts.
- **Ball out.** The whole ball past a touch line or a goal line outside the
  posts: the ball is put back ``restart_inset`` inside the field where it left,
  at the nearest spot at least ``restart_clearance`` clear of every robot.
- **Stuck ball.** A ball that stays within ``stuck_radius`` of one point for
  ``stuck_time_s`` is dropped at the nearest free spot on the halfway line.
- **End.** The match ends by rule (``terminated``) when a goal is scored and
  ``goal_ends_episode`` is set, or when a team reaches ``goal_limit``; it is
  cut (``truncated``) when ``duration_s`` of match time have passed.

The referee only decides; the env carries out its restarts on the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.param_checks import ParameterError, require, require_non_negative, require_positive
from teamserver.formation import KICKOFF
from teamserver.team_frame import (  # noqa: F401 - re-exported: the rules name them
    TEAM_SIGN,
    TEAMS,
    Pose,
    from_team_frame,
    other_team,
    to_team_frame,
)
from ubot_env.field import goal_scored
from ubot_env.params import FieldParams


@dataclass(frozen=True)
class MatchRules:
    """What the referee enforces. Poses are team frame: x m, y m, θ rad."""

    duration_s: float = 120.0  # s of match time; then the episode is truncated
    goal_ends_episode: bool = False  # a goal terminates the episode (else: kick-off)
    goal_limit: int | None = None  # goals by one team that end the match (None: no limit)
    first_kickoff: str = "random"  # "blue", "yellow" or "random" (the env's generator)
    kicking_formation: tuple[Pose, Pose] = KICKOFF.kicking_formation  # teamserver.formation
    defending_formation: tuple[Pose, Pose] = KICKOFF.defending_formation
    formation_jitter: float = 0.05  # m; uniform ± on each formation x and y (0: exact)
    restart_inset: float = 0.15  # m; a ball out is put back this far inside the line
    restart_clearance: float = 0.15  # m; free space between a placed ball and any robot body
    stuck_time_s: float | None = 10.0  # s; None disables the stuck-ball rule
    stuck_radius: float = 0.10  # m

    def __post_init__(self) -> None:
        numbers = ("duration_s", "stuck_radius", "formation_jitter", "restart_inset",
                   "restart_clearance", "stuck_time_s", "goal_limit")
        for name in numbers:  # True is an int to Python, never a duration or a count here
            require(self, name, not isinstance(getattr(self, name), bool),
                    "must be a number, not a boolean")
        require(self, "goal_ends_episode", isinstance(self.goal_ends_episode, bool),
                "must be True or False")
        require_positive(self, "duration_s", "stuck_radius")
        require_non_negative(self, "formation_jitter", "restart_inset", "restart_clearance")
        require(self, "first_kickoff", self.first_kickoff in (*TEAMS, "random"),
                "must be 'blue', 'yellow' or 'random'")
        if self.goal_limit is not None:
            require(self, "goal_limit", isinstance(self.goal_limit, int) and self.goal_limit >= 1,
                    "must be None or an integer >= 1")
        if self.stuck_time_s is not None:
            require_positive(self, "stuck_time_s")
        for name in ("kicking_formation", "defending_formation"):
            poses = getattr(self, name)
            require(self, name, isinstance(poses, tuple | list) and len(poses) == 2 and all(
                isinstance(p, tuple | list) and len(p) == 3 and all(
                    isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                    for v in p) for p in poses),
                "must be two finite (x, y, theta) poses")
            require(self, name, all(p[0] < 0 for p in poses), "must lie in the team's own half")

    def ticks(self, seconds: float, tick_ms: int, name: str) -> int:
        """``seconds`` as a whole number of ticks; fails if it is not one."""
        ticks = seconds * 1000.0 / tick_ms
        if abs(ticks - round(ticks)) > 1e-6 or round(ticks) < 1:
            raise ParameterError(f"MatchRules.{name} must be a whole number of {tick_ms} ms "
                                 f"ticks (got {seconds!r})")
        return int(round(ticks))


EVENT_KINDS = ("goal", "ball_out", "stuck", "kickoff")  # every MatchEvent.kind


@dataclass(frozen=True)
class MatchEvent:
    """Something the referee saw. ``team`` is the scorer for a goal, else None."""

    kind: str  # one of EVENT_KINDS
    time_ms: int  # match time
    team: str | None = None
    where: tuple[float, float] = (0.0, 0.0)  # world m: where the ball was
    ball_to: tuple[float, float] = (0.0, 0.0)  # world m: where the restart puts it


@dataclass
class Score:
    blue: int = 0
    yellow: int = 0

    def of(self, team: str) -> int:
        return self.blue if team == "blue" else self.yellow

    def add(self, team: str) -> None:
        setattr(self, team, self.of(team) + 1)


@dataclass
class _Stuck:
    anchor: tuple[float, float] = (0.0, 0.0)
    since_ms: int = 0


@dataclass
class Referee:
    """Applies :class:`MatchRules` to what happens on a field.

    Call :meth:`start` at the episode's start and :meth:`check` once per tick
    with the truth; each returns the event to carry out (or None).
    """

    rules: MatchRules
    field_params: FieldParams
    ball_radius: float
    robot_radius: float
    tick_ms: int
    score: Score = field(default_factory=Score)
    events: list[MatchEvent] = field(default_factory=list)
    kickoff_team: str = "blue"
    ended: bool = False  # by rule (terminated)
    _stuck: _Stuck = field(default_factory=_Stuck)

    def __post_init__(self) -> None:
        self.duration_ticks = self.rules.ticks(self.rules.duration_s, self.tick_ms, "duration_s")
        self.stuck_ms = (None if self.rules.stuck_time_s is None else self.tick_ms
                         * self.rules.ticks(self.rules.stuck_time_s, self.tick_ms, "stuck_time_s"))
        # Placement candidates: a 5 cm grid out to 1.5 m, nearest first.
        g = np.arange(-30, 31) * 0.05
        xx, yy = np.meshgrid(g, g)
        offsets = np.column_stack([xx.ravel(), yy.ravel()])
        order = np.argsort(np.hypot(offsets[:, 0], offsets[:, 1]), kind="stable")
        self._offsets = offsets[order]

    # --- episode ---------------------------------------------------------------------------
    def start(self, rng: np.random.Generator) -> MatchEvent:
        """A new match: score 0–0, and the first kick-off."""
        self.score = Score()
        self.events = []
        self.ended = False
        first = self.rules.first_kickoff
        self.kickoff_team = TEAMS[int(rng.integers(0, 2))] if first == "random" else first
        return self._kickoff(0)

    def _kickoff(self, time_ms: int) -> MatchEvent:
        event = MatchEvent("kickoff", time_ms, self.kickoff_team)
        self.events.append(event)
        self._stuck = _Stuck((0.0, 0.0), time_ms)
        return event

    def formation(self, rng: np.random.Generator) -> list[Pose]:
        """World poses of robots blue_0, blue_1, yellow_0, yellow_1 for the current kick-off."""
        poses = []
        jitter = self.rules.formation_jitter
        for team in TEAMS:
            formation = (self.rules.kicking_formation if team == self.kickoff_team
                         else self.rules.defending_formation)
            for k, (x, y, theta) in enumerate(formation):
                if jitter and not (team == self.kickoff_team and k == 0):
                    # The kicker stays on its mark behind the ball; the others vary.
                    dx, dy = rng.uniform(-jitter, jitter, 2)
                    x, y = x + float(dx), y + float(dy)
                poses.append(from_team_frame(team, x, y, theta))
        return poses

    # --- each tick ---------------------------------------------------------------------------
    def check(self, time_ms: int, ball: tuple[float, float],
              robots: np.ndarray) -> MatchEvent | None:
        """The event this tick, if any. ``time_ms`` is match time; ``robots`` (n, 3) world."""
        f, r = self.field_params, self.ball_radius
        bx, by = ball
        scored = goal_scored(f, bx, by, r)
        if scored:
            team = "blue" if scored > 0 else "yellow"
            self.score.add(team)
            limit = self.rules.goal_limit
            self.ended = self.rules.goal_ends_episode or (
                limit is not None and self.score.of(team) >= limit)
            self.kickoff_team = other_team(team)
            event = MatchEvent("goal", time_ms, team, (bx, by), (0.0, 0.0))
            self.events.append(event)
            if not self.ended:
                self._kickoff(time_ms)
            return event
        if abs(bx) > f.half_length + r or abs(by) > f.half_width + r:
            inset = self.rules.restart_inset
            spot = (float(np.clip(bx, -(f.half_length - inset), f.half_length - inset)),
                    float(np.clip(by, -(f.half_width - inset), f.half_width - inset)))
            return self._place("ball_out", time_ms, (bx, by), spot, robots)
        stuck = self._stuck
        if self.stuck_ms is not None:
            ax, ay = stuck.anchor
            if math.hypot(bx - ax, by - ay) > self.rules.stuck_radius:
                stuck.anchor, stuck.since_ms = (bx, by), time_ms
            elif time_ms - stuck.since_ms >= self.stuck_ms:
                limit_y = f.half_width - self.rules.restart_inset
                return self._place("stuck", time_ms, (bx, by),
                                   (0.0, float(np.clip(by, -limit_y, limit_y))), robots)
        return None

    def _place(self, kind: str, time_ms: int, where: tuple[float, float],
               spot: tuple[float, float], robots: np.ndarray) -> MatchEvent:
        to = self.free_spot(spot, robots)
        event = MatchEvent(kind, time_ms, None, where, to)
        self.events.append(event)
        self._stuck = _Stuck(to, time_ms)
        return event

    def free_spot(self, spot: tuple[float, float], robots: np.ndarray) -> tuple[float, float]:
        """The nearest point to ``spot`` inside the field (by the inset) clear of every robot."""
        f = self.field_params
        inset = self.rules.restart_inset
        candidates = self._offsets + np.asarray(spot)
        inside = ((np.abs(candidates[:, 0]) <= f.half_length - inset + 1e-9)
                  & (np.abs(candidates[:, 1]) <= f.half_width - inset + 1e-9))
        candidates = candidates[inside]
        clear = self.robot_radius + self.ball_radius + self.rules.restart_clearance
        if len(robots):
            d = np.hypot(candidates[:, None, 0] - robots[None, :, 0],
                         candidates[:, None, 1] - robots[None, :, 1])
            candidates = candidates[(d >= clear).all(axis=1)]
        if not len(candidates):  # pragma: no cover - four robots cannot cover 3 m around a spot
            return spot
        return float(candidates[0, 0]), float(candidates[0, 1])

    # --- the clock -------------------------------------------------------------------------
    def time_up(self, match_ticks: int) -> bool:
        return match_ticks >= self.duration_ticks


RESET_OPTIONS = ("poses", "ball", "boot_offsets_ms")  # what ``reset(options=...)`` accepts
# PettingZoo's parallel_api_test calls reset(options={"options": 1}) to see that reset takes
# options at all; that one placeholder is ignored so the official checker runs unchanged.
_API_TEST_PROBE = {"options": 1}


def _numbers(value: object, sizes: tuple[int, ...]) -> tuple[float, ...] | None:
    """``value`` as finite floats if it is a sequence of one of ``sizes``, else None."""
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or \
            len(value) not in sizes:  # type: ignore[arg-type]
        return None
    if not all(isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)
               for v in value):  # type: ignore[attr-defined]
        return None
    out = tuple(float(v) for v in value)  # type: ignore[attr-defined]
    return out if all(math.isfinite(v) for v in out) else None


def check_placement(options: object, field: FieldParams, robot_radii: tuple[float, ...],
                    ball_radius: float, names: tuple[str, ...]
                    ) -> tuple[list[Pose] | None, tuple[float, ...], object]:
    """Check ``reset(options=...)``: only known keys; each robot (named by ``names``) and the
    ball wholly inside the walls; no two robots overlapping. Returns (poses or None, ball
    (x, y) or (x, y, vx, vy), boot offsets or None); raises ParameterError naming what was
    wrong."""
    if options is None or options == _API_TEST_PROBE:
        options = {}
    if not isinstance(options, dict):
        raise ParameterError(f"reset options must be a dict with keys {', '.join(RESET_OPTIONS)}"
                             f" (got {type(options).__name__})")
    unknown = sorted(map(str, set(options) - set(RESET_OPTIONS)))
    if unknown:
        raise ParameterError(f"reset options: unknown {', '.join(map(repr, unknown))}; the "
                             f"options are {', '.join(RESET_OPTIONS)}")
    half_x, half_y = field.wall_half_length, field.wall_half_width
    poses = options.get("poses")
    if poses is not None:
        if isinstance(poses, str | bytes) or not hasattr(poses, "__len__") or \
                len(poses) != len(names):
            raise ParameterError(f"reset options 'poses': need {len(names)} poses (x, y, "
                                 f"theta), one per robot {', '.join(names)} (got {poses!r})")
        checked = []
        for name, pose, radius in zip(names, poses, robot_radii, strict=True):
            numbers = _numbers(pose, (3,))
            if numbers is None:
                raise ParameterError(f"reset options 'poses': {name} must be three finite "
                                     f"numbers (x m, y m, theta rad) (got {pose!r})")
            x, y, _ = numbers
            if abs(x) + radius > half_x or abs(y) + radius > half_y:
                raise ParameterError(
                    f"reset options 'poses': {name} at ({x:g}, {y:g}) is not wholly inside the "
                    f"walls (|x| <= {half_x - radius:.3f} m, |y| <= {half_y - radius:.3f} m)")
            checked.append(numbers)
        for i in range(len(checked)):
            for j in range(i + 1, len(checked)):
                gap = math.dist(checked[i][:2], checked[j][:2])
                if gap < robot_radii[i] + robot_radii[j]:
                    raise ParameterError(
                        f"reset options 'poses': {names[i]} and {names[j]} overlap (centres "
                        f"{gap:.3f} m apart, bodies need {robot_radii[i] + robot_radii[j]:.3f})")
        poses = checked
    ball = _numbers(options.get("ball", (0.0, 0.0)), (2, 4))
    if ball is None:
        raise ParameterError(f"reset options 'ball' must be (x, y) or (x, y, vx, vy), finite "
                             f"numbers in m and m/s (got {options.get('ball')!r})")
    if abs(ball[0]) + ball_radius > half_x or abs(ball[1]) + ball_radius > half_y:
        raise ParameterError(f"reset options 'ball' at ({ball[0]:g}, {ball[1]:g}) is not wholly "
                             f"inside the walls (|x| <= {half_x - ball_radius:.3f} m, "
                             f"|y| <= {half_y - ball_radius:.3f} m)")
    return poses, ball, options.get("boot_offsets_ms")
