"""The scripted baseline team: one attacker, one defender, from observations alone.

Everything here works in the **team frame** (the team attacks +x; the
opponent goal is at ``(+half_length, 0)``, its own at ``(−half_length, 0)``),
so the same code plays blue or yellow. Each decision the team:

1. **Estimates the ball.** If one of its robots' status packets says
   possession, the ball is in that robot's mouth. Otherwise it takes the
   vision detection, ``age`` seconds old, and rolls it on along its fitted
   velocity with the ball's rolling deceleration (0.4 m/s²).
2. **Splits the roles.** The robot nearer the ball attacks, the other
   defends; the attacker keeps its role until the other is nearer by
   ``ROLE_HYSTERESIS`` (so the roles do not flicker), ``_0`` attacks on a tie,
   and nobody swaps while the defender is clearing.
3. **Attacks.** The attacker picks where the ball should go: the point of the
   opponent goal whose shot line is least covered by the other robots or,
   when every shot is blocked, a short dribble past the blockers, trying a
   random side first (both choices are kept while they stay good, so the
   robot does not dither, and two baseline teams do not mirror each other).
   It drives behind the ball on that line, going round the ball when on the
   wrong side, so it never pushes it toward its own goal, and faces along the
   line all the way; lined up, it drives onto the ball with the dribbler on
   and pushes it along. When its heading would put a kick into the open goal
   from within ``SHOOT_RANGE``, it arms the kicker ("on_ball", level 9),
   which fires as soon as the ball sensor sees the ball. A ball that does not
   move while the attacker pushes it (pinned against a robot; the referee
   would re-drop it after 10 s) makes the attacker work it sideways for a
   moment, away from a touch line near it, else to a random side.
4. **Defends.** The defender stands on the line from its goal's centre toward
   the ball, ``DEFENDER_DISTANCE`` out, facing the ball, and steps onto the
   path of a ball rolling into its goal. When the ball comes into its zone
   (own half, within ``CLEAR_ZONE`` of the goal centre) it goes to the ball
   the attacker's way and kicks it upfield as soon as it faces upfield, while
   the attacker waits just outside the zone for the clearance.

A goal (the score in the observation changes) starts a new play: roles,
aims and the stall detector start afresh. Small pure functions do the
geometry (points are ``(x, y)`` tuples in metres, angles in radians, team
frame); :class:`BaselineTeam` keeps only the state the hysteresis, the
commitments and the stall detector need. Against a team that stands still it
scores about 11 goals in a 60 s match, with either vision profile.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import Final

import numpy as np

from agents.geometry import (
    Point,
    add,
    angle_diff,
    angle_of,
    ball_frame,
    from_angle,
    line_clearance,
    norm,
    sub,
    unit,
)
from agents.team import Actions, Observations, TeamSpec
from teamserver.observation import AGE_CAP, ObservedRobot, TeamCommand, decode_observation
from ubot_env.params import BallParams, RobotParams

# math functions without a mypyc primitive, bound once: compiled, math.<name>(...) looks
# the name up in the module at every call, a third of the call's cost.
_hypot: Final = math.hypot

# --- the robot and the ball: the default U-bot's; TeamSpec gives the real ones --------
_ROBOT, _BALL = RobotParams(), BallParams()
ROBOT_RADIUS = _ROBOT.radius  # m; 0.11
BALL_RADIUS = _BALL.radius  # m; 0.0215, golf ball
MOUTH_REACH = _ROBOT.front_offset + BALL_RADIUS  # m; centre to a ball touching the flat front
BALL_DECELERATION = _BALL.rolling_deceleration  # m/s²; 0.4, rolling ball
KICK_FORCE = 9  # level 1..9; 9 gives 2.8 m/s (paper Sec. 4)

# --- roles ----------------------------------------------------------------------------------
ROLE_HYSTERESIS = 0.3  # m; the defender takes over only when this much nearer the ball

# --- getting to the ball ----------------------------------------------------------------------
APPROACH_STANDOFF = 0.25  # m; farthest the robot waits behind the ball while lining up
ROUND_CLEARANCE = 0.30  # m; ball centre to robot centre while going round the ball
ROUND_LOOKAHEAD = 0.4  # m; waypoints round the ball are set at least this far off
ROUND_AHEAD = 0.10  # m; ahead of the ball by less than this, the robot heads for a spot
#                     beside and behind it (else it would crawl onto the spot level with it)
BACKOFF_PER_M = 1.5  # m of standoff per m the robot is off the line through the ball
BACKOFF_PER_RAD = 0.3  # m of standoff per rad of heading error
PRESS = 0.18  # m; the final target lies this far past the touching spot, so the robot meets
#              the ball at speed (more beat less in baseline matches: 0.18 m beat 0.05 m and
#              0.35 m)
DRIBBLE_LEAD = 0.35  # m; with the ball in the mouth, the target this far ahead of it
DRIBBLER_NEAR = 0.5  # m; the dribbler spins when the ball is this near

# --- shooting ---------------------------------------------------------------------------------
SHOOT_RANGE = 1.5  # m; ball to the opponent goal centre, farthest shot (nearer beats a
#                     blocking defender: 3.5 m lost 1–32 to 1.5 m in 40 baseline matches)
GOAL_MARGIN = 0.07  # m; aim this far inside the posts (ball radius plus heading error)
SHOT_CLEARANCE = ROBOT_RADIUS + BALL_RADIUS + 0.03  # m; a robot centre this near a line blocks
CLEARANCE_HYSTERESIS = 0.02  # m; a kept shot or dribble line may be this much tighter
AIM_POINTS = 9  # candidate aim points across the goal mouth
DRIBBLE_STEP = 0.6  # m; how far ahead a dribble past blockers aims
DRIBBLE_COMMIT_S = 1.0  # s; a new dribble heading is kept at least this long
DRIBBLE_ANGLES = tuple(math.radians(a) for a in (0, 20, 40, 60, 80))  # off the goal, each side
PATH_CLEARANCE = 2 * ROBOT_RADIUS + 0.05  # m; centre to centre when driving past a robot

# --- getting unstuck (the referee re-drops a ball that stays within 0.1 m for 10 s) --------
STALL_RADIUS = 0.08  # m; the ball moving less than this ...
STALL_S = 2.5  # s; ... for this long while the attacker touches it is stalled
STALL_CONTACT = 0.05  # m; mouth to ball that counts as touching
ESCAPE_S = 1.2  # s; then the attacker works the ball sideways (a random side) this long
ESCAPE_ROOM = 0.5  # m; nearer a touch line than this, it works the ball away from the line

# --- defending --------------------------------------------------------------------------------
DEFENDER_DISTANCE = 0.6  # m; from the own goal's centre toward the ball
CLEAR_ZONE = 1.0  # m; a ball in the own half this near the own goal centre is cleared
#                   (1.0 m beat 1.4 m 21–7 in 40 baseline matches)
SHOT_SPEED = 0.5  # m/s; a ball this fast heading into the own goal is a shot to block
BLOCK_MARGIN = 0.15  # m; outside the posts that still counts as on target
CLEAR_HEADING = math.radians(65.0)  # rad; a clearance goes within this of straight upfield
SUPPORT_DISTANCE = CLEAR_ZONE + 0.4  # m; where the attacker waits meanwhile, from the goal


# --- the ball and the robots (pure, team frame) ---------------------------------------------
def extrapolate_ball(ball: ObservedRobot, deceleration: float = BALL_DECELERATION) -> Point:
    """Where a ball seen ``ball.age`` s ago is now, rolling on along its velocity."""
    speed = _hypot(ball.vx, ball.vy)
    if speed < 1e-6 or ball.age <= 0.0:
        return ball.x, ball.y
    t = min(ball.age, speed / deceleration)  # it stops after speed/deceleration
    travel = speed * t - 0.5 * deceleration * t * t
    return ball.x + ball.vx / speed * travel, ball.y + ball.vy / speed * travel


def rolled_velocity(ball: ObservedRobot, deceleration: float = BALL_DECELERATION) -> Point:
    """The velocity of a ball seen ``ball.age`` s ago, now (rolling slows it)."""
    speed = _hypot(ball.vx, ball.vy)
    if speed < 1e-6:
        return 0.0, 0.0
    factor = max(0.0, speed - deceleration * max(0.0, ball.age)) / speed
    return ball.vx * factor, ball.vy * factor


def mouth_point(robot: ObservedRobot, reach: float = MOUTH_REACH) -> Point:
    """Where a ball held in ``robot``'s mouth is."""
    return robot.x + reach * math.cos(robot.theta), robot.y + reach * math.sin(robot.theta)


def choose_aim(ball: Point, goal_x: float, half_open: float, obstacles: list[Point],
               prefer_y: float = 0.0, points: int = AIM_POINTS) -> tuple[Point, float]:
    """The point on the goal line (``|y| <= half_open``) whose shot line from ``ball`` is
    clearest of ``obstacles``, and that clearance (m); among lines clear by a good margin,
    the one nearest ``prefer_y``."""
    best, best_key = ((goal_x, 0.0), -math.inf), (-math.inf, 0.0)
    for k in range(points):
        y = -half_open + 2 * half_open * k / (points - 1)
        clearance = line_clearance(ball, (goal_x, y), obstacles)
        key = (min(clearance, SHOT_CLEARANCE + 0.1), -abs(y - prefer_y))
        if key > best_key:
            best, best_key = ((goal_x, y), clearance), key
    return best


def dribble_heading(ball: Point, toward: Point, obstacles: list[Point], side: float = 1.0,
                    step: float = DRIBBLE_STEP) -> float:
    """The heading, nearest the one to ``toward``, along which ``ball`` can be dribbled
    ``step`` clear of ``obstacles``; ``side`` (±1) says which way to try first."""
    goal_heading = angle_of(sub(toward, ball))
    for offset in DRIBBLE_ANGLES:
        for s in (side, -side):
            heading = goal_heading + s * offset
            if dribble_clear(ball, heading, obstacles, step) > SHOT_CLEARANCE:
                return heading
    return goal_heading + side * DRIBBLE_ANGLES[-1]


def dribble_clear(ball: Point, heading: float, obstacles: list[Point],
                  step: float = DRIBBLE_STEP) -> float:
    """Clearance of the dribble ``step`` from ``ball`` along ``heading``."""
    return line_clearance(ball, add(ball, from_angle(heading), step), obstacles)


def approach_target(robot: Point, heading: float, ball: Point, direction: Point) -> Point:
    """Where to drive to push ``ball`` along ``direction`` (a unit vector).

    In front of or beside the ball, a spot beside it on the robot's own side
    (so the robot goes round, never pushing the ball back); behind it, a spot
    on the line through the ball that closes in as the robot lines up and
    faces along ``direction``, until it lies ``PRESS`` past the spot where the
    mouth touches the ball (so the robot drives through it)."""
    along, left = ball_frame(robot, ball, direction)
    if along > -0.5 * MOUTH_REACH:
        s = 1.0 if left >= 0.0 else -1.0
        beside = add(ball, (-direction[1] * s, direction[0] * s), ROUND_CLEARANCE)
        return beside if along > ROUND_AHEAD else add(beside, direction, -0.5 * ROUND_CLEARANCE)
    error = abs(angle_diff(heading, angle_of(direction)))
    backoff = min(APPROACH_STANDOFF, BACKOFF_PER_M * abs(left) + BACKOFF_PER_RAD * error)
    return add(ball, direction, -(MOUTH_REACH - PRESS + backoff))


def detour(start: Point, target: Point, obstacles: list[Point],
           clearance: float = PATH_CLEARANCE) -> Point:
    """``target``, or a waypoint beside the nearest obstacle ahead that blocks the straight
    way (one beside or behind ``start`` is not in the way: two robots side by side would
    otherwise keep stepping round each other)."""
    way = unit(sub(target, start))
    length = norm(sub(target, start))
    blocking = []
    for o in obstacles:
        along, left = ball_frame(o, start, way)
        if 0.0 < along < length and abs(left) < clearance and norm(sub(o, target)) > clearance:
            blocking.append((along, left, o))
    if not blocking:
        return target
    _, left, o = min(blocking)
    s = -1.0 if left > 0.0 else 1.0  # pass on the side away from the obstacle
    return add(o, (-way[1] * s, way[0] * s), clearance)


def carrot(start: Point, waypoint: Point, lookahead: float) -> Point:
    """``waypoint`` pushed out along the way to at least ``lookahead`` from ``start``: the
    firmware brakes for every target, so a waypoint to pass through is set beyond."""
    gap = norm(sub(waypoint, start))
    return waypoint if gap >= lookahead or gap < 1e-9 else add(
        start, sub(waypoint, start), lookahead / gap)


def kick_on_target(origin: Point, heading: float, goal_x: float, half_open: float,
                   obstacles: list[Point]) -> bool:
    """Whether a ball kicked from ``origin`` along ``heading`` crosses the line
    ``x = goal_x`` within ``|y| <= half_open``, its path clear of ``obstacles``."""
    c, s = math.cos(heading), math.sin(heading)
    if c <= 1e-3:
        return False
    hit = (goal_x, origin[1] + (goal_x - origin[0]) / c * s)
    return abs(hit[1]) <= half_open and line_clearance(origin, hit, obstacles) > SHOT_CLEARANCE


def defender_post(ball: Point, own_goal: Point, distance: float = DEFENDER_DISTANCE) -> Point:
    """The spot ``distance`` from the own goal's centre toward the ball (kept in front of the
    goal line when the ball is level with it or behind)."""
    way = unit(sub(ball, own_goal))
    if way[0] < 0.2:
        way = unit((0.2, math.copysign(1.0, way[1])))
    return add(own_goal, way, distance)


def intercept_point(ball: Point, velocity: Point, post: Point, goal_x: float,
                    half_width: float, min_speed: float = SHOT_SPEED) -> Point | None:
    """Where on the path of a ball rolling toward the goal line ``x = goal_x`` (within
    ``|y| <= half_width`` there) a robot at ``post`` should stand to block it: the point of
    the path nearest ``post``. None when the ball is not such a shot."""
    speed = norm(velocity)
    if speed < min_speed or (goal_x - ball[0]) * velocity[0] <= 0.0:
        return None
    t = (goal_x - ball[0]) / velocity[0]
    if abs(ball[1] + velocity[1] * t) > half_width:
        return None
    way = unit(velocity)
    along = max(0.0, (post[0] - ball[0]) * way[0] + (post[1] - ball[1]) * way[1])
    return add(ball, way, along)


def pick_attacker(distances: tuple[float, ...], current: int | None,
                  hysteresis: float = ROLE_HYSTERESIS) -> int:
    """Index (0 or 1) of the robot that attacks: the nearer one, the current attacker
    keeping the role until the other is ``hysteresis`` nearer; 0 on a tie."""
    if current is None:
        return 0 if distances[0] <= distances[1] else 1
    other = 1 - current
    return other if distances[other] < distances[current] - hysteresis else current


# --- the team -------------------------------------------------------------------------------
class BaselineTeam:
    """An attacker and a defender in the team frame; see the module docstring.

    After each :meth:`act`, ``intents[agent]`` says in a word or two what the
    robot is doing and ``commands[agent]`` holds the command sent.
    """

    def reset(self, spec: TeamSpec, seed: int | None = None) -> None:
        self.spec = spec
        # The ball's and the robots' own sizes from the spec; the tactics' distances below
        # assume robots the size of the default U-bot.
        self.reach = [rp.front_offset + spec.ball.radius for rp in spec.robots]
        self.deceleration = spec.ball.rolling_deceleration
        f = spec.field
        self.goal_x = f.half_length
        self.own_goal: Point = (-f.half_length, 0.0)
        self.half_open = f.goal_width / 2 - GOAL_MARGIN
        self.half_goal = f.goal_width / 2
        self.step = 0
        self.rng = np.random.default_rng(seed)  # breaks ties between sides
        self.window = max(1, round(STALL_S / spec.decision_s)) + 1
        self.score: tuple[int, int] | None = None
        self._new_play()
        self.intents: dict[str, str] = {}
        self.commands: dict[str, TeamCommand] = {}

    def _new_play(self) -> None:
        """Forget the last play (at the start and at each kick-off after a goal)."""
        self.attacker: int | None = None
        self.aim_y = 0.0  # last aim point on the goal line, m
        self.shooting = False  # whether the last decision had a clear shot
        self.dribble: float | None = None  # heading of the dribble past blockers, rad
        self.dribble_until = -1  # decision until which that heading is kept come what may
        self.ball_history: deque[Point] = deque(maxlen=self.window)
        self.touching: deque[bool] = deque(maxlen=self.window)
        self.escape_until = -1  # decision at which an escape from a stall ends
        self.escape_side = 1.0

    # --- a decision -------------------------------------------------------------------------
    def act(self, observations: Observations) -> Actions:
        if not observations:
            return {}
        self.step += 1
        decoded = {a: decode_observation(o) for a, o in observations.items()}
        view = next(iter(decoded.values()))  # vision and the clock are the same for both
        score = (view.goals_for, view.goals_against)
        if score != self.score:  # a goal: everyone is back in formation for a kick-off
            self.score = score
            self._new_play()
        robots = own_robots(decoded, self.spec.agents)
        ball = next((mouth_point(r, self.reach[k]) for k, r in enumerate(robots)
                     if r is not None and r.possession), None)
        velocity = (0.0, 0.0)
        if ball is None:
            ball = extrapolate_ball(view.ball, self.deceleration)
            velocity = rolled_velocity(view.ball, self.deceleration)
        opponents = [(o.x + o.vx * o.age, o.y + o.vy * o.age) for o in view.vision[2:]
                     if o.age < AGE_CAP]
        distances = tuple(math.inf if r is None else norm(sub((r.x, r.y), ball))
                          for r in robots)
        clearing = self.in_clear_zone(ball)
        if self.attacker is None or not clearing:
            self.attacker = pick_attacker(distances, self.attacker)
        self._watch_stall(ball, distances[self.attacker])

        actions: Actions = {}
        for k, agent in enumerate(self.spec.agents):
            me, mate = robots[k], robots[1 - k]
            if agent not in observations or me is None:
                continue  # no pose known yet (just after a kick-off): hold
            others = [*opponents] + ([] if mate is None else [(mate.x, mate.y)])
            if k == self.attacker:
                mode, command = (self._support(me, ball, others) if clearing
                                 else self._attack(me, ball, others))
            else:
                mode, command = (self._clear(me, ball, others) if clearing
                                 else self._guard(me, ball, velocity, others))
            self.intents[agent], self.commands[agent] = mode, command
            actions[agent] = self.spec.codec.encode_absolute(command, (me.x, me.y, me.theta))
        return actions

    def in_clear_zone(self, ball: Point) -> bool:
        return ball[0] < 0.0 and norm(sub(ball, self.own_goal)) < CLEAR_ZONE

    def _watch_stall(self, ball: Point, attacker_distance: float) -> None:
        """Start an escape when the ball has not moved while the attacker touched it."""
        self.ball_history.append(ball)
        self.touching.append(attacker_distance < MOUTH_REACH + STALL_CONTACT)
        if (len(self.ball_history) == self.ball_history.maxlen and all(self.touching)
                and all(norm(sub(p, ball)) < STALL_RADIUS for p in self.ball_history)):
            self.escape_until = self.step + round(ESCAPE_S / self.spec.decision_s)
            room = self.spec.field.half_width - ESCAPE_ROOM
            self.escape_side = (-math.copysign(1.0, ball[1]) if abs(ball[1]) > room
                                else 1.0 if self.rng.random() < 0.5 else -1.0)
            self.ball_history.clear()

    # --- the attacker -------------------------------------------------------------------------
    def _attack(self, me: ObservedRobot, ball: Point, others: list[Point]
                ) -> tuple[str, TeamCommand]:
        goal_centre = (self.goal_x, 0.0)
        aim, clearance = choose_aim(ball, self.goal_x, self.half_open, others, self.aim_y)
        margin = -CLEARANCE_HYSTERESIS if self.shooting else CLEARANCE_HYSTERESIS
        self.shooting = clearance > SHOT_CLEARANCE + margin
        may_shoot = self.shooting and norm(sub(goal_centre, ball)) < SHOOT_RANGE
        if self.step < self.escape_until:
            mode, heading = "escape", math.copysign(math.pi / 2, self.escape_side)
            may_shoot = False
        elif self.shooting:
            mode, heading = "shoot" if may_shoot else "advance", angle_of(sub(aim, ball))
            self.aim_y, self.dribble = aim[1], None
        else:
            mode, heading = "dribble", self._dribble_heading(ball, goal_centre, others)

        def on_target(origin: Point, theta: float) -> bool:
            return may_shoot and kick_on_target(origin, theta, self.goal_x, self.half_open,
                                                others)

        return self._take_ball(mode, me, ball, from_angle(heading), others, on_target)

    def _dribble_heading(self, ball: Point, goal: Point, others: list[Point]) -> float:
        """The dribble heading past blockers: kept for ``DRIBBLE_COMMIT_S``, then while it
        stays clear and upfield; a new one tries a side picked at random first (so two
        baseline teams facing each other do not mirror each other for ever)."""
        kept, goal_heading = self.dribble, angle_of(sub(goal, ball))
        if kept is None or self.step >= self.dribble_until and (
                abs(angle_diff(kept, goal_heading)) > math.pi / 2
                or dribble_clear(ball, kept, others) < SHOT_CLEARANCE - CLEARANCE_HYSTERESIS):
            side = 1.0 if self.rng.random() < 0.5 else -1.0
            kept = dribble_heading(ball, goal, others, side)
            self.dribble_until = self.step + round(DRIBBLE_COMMIT_S / self.spec.decision_s)
        self.dribble = kept
        return kept

    def _take_ball(self, mode: str, me: ObservedRobot, ball: Point, direction: Point,
                   others: list[Point], kick_now: Callable[[Point, float], bool]
                   ) -> tuple[str, TeamCommand]:
        """Get behind ``ball``, push it along ``direction``, kick when ``kick_now(ball,
        heading)`` says a kick from here would go where it should."""
        here = (me.x, me.y)
        heading = angle_of(direction)
        along, _ = ball_frame(here, ball, direction)
        if me.possession:
            target = add(ball, direction, DRIBBLE_LEAD)
        else:
            target = approach_target(here, me.theta, ball, direction)
            if along > -0.5 * MOUTH_REACH:  # going round: keep clear of the others
                target = carrot(here, detour(here, target, others), ROUND_LOOKAHEAD)
        kick = "on_ball" if along < 0.0 and kick_now(ball, me.theta) else "none"
        dribbler = norm(sub(ball, here)) < DRIBBLER_NEAR
        return mode, TeamCommand(*target, heading, kick, KICK_FORCE, dribbler)

    def _support(self, me: ObservedRobot, ball: Point, others: list[Point]
                 ) -> tuple[str, TeamCommand]:
        """While the defender clears: wait upfield of the ball, just outside the zone."""
        spot = defender_post(ball, self.own_goal, SUPPORT_DISTANCE)
        facing = angle_of(sub(ball, spot))
        return "support", TeamCommand(*detour((me.x, me.y), spot, others), facing)

    # --- the defender -------------------------------------------------------------------------
    def _guard(self, me: ObservedRobot, ball: Point, velocity: Point, others: list[Point]
               ) -> tuple[str, TeamCommand]:
        post = defender_post(ball, self.own_goal)
        block = intercept_point(ball, velocity, post, self.own_goal[0],
                                self.half_goal + BLOCK_MARGIN)
        mode, spot = ("guard", post) if block is None else ("block", block)
        facing = angle_of(sub(ball, spot))
        return mode, TeamCommand(*detour((me.x, me.y), spot, others), facing)

    def _clear(self, me: ObservedRobot, ball: Point, others: list[Point]
               ) -> tuple[str, TeamCommand]:
        away = angle_of(sub(ball, self.own_goal))
        away = max(-CLEAR_HEADING, min(CLEAR_HEADING, away))

        def upfield(origin: Point, theta: float) -> bool:
            return abs(theta) < CLEAR_HEADING

        return self._take_ball("clear", me, ball, from_angle(away), others, upfield)


def own_robots(decoded: dict, agents: tuple[str, str]) -> list[ObservedRobot | None]:
    """Both own robots (in ``agents`` order) from their status packets, read from the
    robot's own observation or else its mate's; from vision where no status has come
    since a kick-off; None where neither knows it."""
    robots: list[ObservedRobot | None] = [None, None]
    sources = [(k, agent, who) for who in ("me", "mate") for k, agent in enumerate(agents)]
    for k, agent, who in sources:
        j = k if who == "me" else 1 - k
        if agent in decoded and robots[j] is None:
            status = getattr(decoded[agent], who)
            seen = decoded[agent].vision[0 if who == "me" else 1]
            if status.age < AGE_CAP:
                robots[j] = status
            elif seen.age < AGE_CAP:
                robots[j] = seen
    return robots
