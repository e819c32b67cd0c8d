"""What a team server knows, as a fixed-size vector, and what it may say, as an action vector.

A team server has two sources (docs/design.md, "What a policy sees"):
the shared vision frames, late and noisy, and its own robots' status packets
(fused pose, possession). :class:`VisionTracker` keeps the newest detection of
every robot and of the ball and estimates velocities from the last frames;
:class:`ObservationBuilder` turns that, the team's status packets, the score
and the clock into one agent's vector in its team's frame (it attacks +x).
:data:`OBSERVATION_FIELDS` is the one description of that vector: the env's
space bounds, its docstring table and :func:`decode_observation` all come from it.

:class:`ActionCodec` maps the policy's ``Box(-1, 1, (6,))`` to a team-server
command (target pose in the team frame, kick, dribbler) and back.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Final

import numpy as np
from mypy_extensions import mypyc_attr

try:  # the ufunc np.clip ends in (numpy >= 2); its Python wrappers cost four times its work
    from numpy._core.umath import clip as clip_ufunc  # type: ignore[attr-defined]
except ImportError:  # pragma: no cover - numpy 1
    from numpy.core.umath import clip as clip_ufunc  # type: ignore[no-redef]

from teamserver.field import FieldLayout
from teamserver.records import Record
from teamserver.team_frame import Pose
from teamserver.vision import VisionFrame

# math functions without a mypyc primitive, bound once: compiled, math.<name>(...) looks
# the name up in the module at every call, a third of the call's cost.
_remainder: Final = math.remainder

AGE_CAP = 5.0  # s; ages (and never-seen objects) read as this at most
ROBOT_SPEED_CAP = 5.0  # m/s; far above the U-bot's 1.9 m/s top speed
BALL_SPEED_CAP = 10.0  # m/s; above a 2.8 m/s kick from a robot at full speed
GOALS_CAP = 99
TRACK_WINDOW_MS = 150  # ms; velocities are a least-squares fit over this much of the past
TRACK_POINTS = 6  # detections at most in that fit


@mypyc_attr(serializable=True)  # compiled: pickles without calling __init__
@dataclass(frozen=True)
class ObsField:
    name: str
    unit: str
    bound: str  # which bound applies: "x", "y", "unit", "age", "flag", "robot_v", "ball_v", ...
    meaning: str


def _robot_vision_fields(who: str, label: str) -> list[ObsField]:
    return [
        ObsField(f"{who}_vision_x", "m", "x", f"{label}: x in the latest detection"),
        ObsField(f"{who}_vision_y", "m", "y", f"{label}: y in the latest detection"),
        ObsField(f"{who}_vision_cos", "1", "unit", f"{label}: cos θ, latest detection"),
        ObsField(f"{who}_vision_sin", "1", "unit", f"{label}: sin θ, latest detection"),
        ObsField(f"{who}_vision_vx", "m/s", "robot_v", f"{label}: x velocity from the frames"),
        ObsField(f"{who}_vision_vy", "m/s", "robot_v", f"{label}: y velocity from the frames"),
        ObsField(f"{who}_vision_age", "s", "age", f"{label}: age of that detection"),
    ]


def _status_fields(who: str, label: str) -> list[ObsField]:
    return [
        ObsField(f"{who}_status_x", "m", "x", f"{label}: fused x from its status packet"),
        ObsField(f"{who}_status_y", "m", "y", f"{label}: fused y from its status packet"),
        ObsField(f"{who}_status_cos", "1", "unit", f"{label}: cos of the fused θ"),
        ObsField(f"{who}_status_sin", "1", "unit", f"{label}: sin of the fused θ"),
        ObsField(f"{who}_possession", "0/1", "flag", f"{label}: its ball sensor sees the ball"),
        ObsField(f"{who}_status_age", "s", "age", f"{label}: age of that status packet"),
    ]


OBSERVATION_FIELDS: tuple[ObsField, ...] = tuple(
    _status_fields("self", "this robot")
    + _status_fields("mate", "team mate")
    + [
        ObsField("ball_x", "m", "x", "ball: x in the latest detection"),
        ObsField("ball_y", "m", "y", "ball: y in the latest detection"),
        ObsField("ball_vx", "m/s", "ball_v", "ball: x velocity from the frames"),
        ObsField("ball_vy", "m/s", "ball_v", "ball: y velocity from the frames"),
        ObsField("ball_age", "s", "age", "ball: age of that detection"),
    ]
    + _robot_vision_fields("self", "this robot")
    + _robot_vision_fields("mate", "team mate")
    + _robot_vision_fields("opp0", "opponent _0")
    + _robot_vision_fields("opp1", "opponent _1")
    + [
        ObsField("goals_for", "goals", "goals", "this team's score"),
        ObsField("goals_against", "goals", "goals", "the other team's score"),
        ObsField("time_left", "1", "fraction", "match time left, as a fraction of the match"),
        ObsField("since_restart", "s", "age",
                 "since the referee's last kick-off or ball placement (its referee box)"),
    ]
)
OBS_INDEX = {f.name: i for i, f in enumerate(OBSERVATION_FIELDS)}
OBS_SIZE = len(OBSERVATION_FIELDS)
STATUS_ROW: Final = 6  # a status row of ObservationBuilder.snapshot: x, y, cos, sin, flag, age
VISION_ROW: Final = 7  # a vision row: x, y, cos, sin, vx, vy, age


def observation_bounds(field: FieldLayout) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of every observation entry: positions within the walls."""
    ranges = {
        "x": field.wall_half_length, "y": field.wall_half_width, "unit": 1.0,
        "robot_v": ROBOT_SPEED_CAP, "ball_v": BALL_SPEED_CAP,
    }
    low, high = np.empty(OBS_SIZE, np.float32), np.empty(OBS_SIZE, np.float32)
    for i, f in enumerate(OBSERVATION_FIELDS):
        if f.bound in ranges:
            low[i], high[i] = -ranges[f.bound], ranges[f.bound]
        else:
            low[i] = 0.0
            high[i] = {"age": AGE_CAP, "flag": 1.0, "goals": GOALS_CAP, "fraction": 1.0}[f.bound]
    return low, high


def observation_table(field: FieldLayout) -> str:
    """The observation vector as a markdown table: index, name, meaning, unit, range."""
    low, high = observation_bounds(field)
    rows = ["| index | name | meaning | unit | range |", "| --- | --- | --- | --- | --- |"]
    for i, f in enumerate(OBSERVATION_FIELDS):
        rows.append(f"| {i} | `{f.name}` | {f.meaning} | {f.unit} | "
                    f"[{low[i]:g}, {high[i]:g}] |")
    return "\n".join(rows)


# --- vision tracking ------------------------------------------------------------------------
@mypyc_attr(serializable=True)  # compiled: pickles without calling __init__
class _Track:
    """Recent detections of one object: the newest one and a velocity fit."""

    __slots__ = ("points", "pose", "capture_ms")

    def __init__(self) -> None:
        self.points: deque[tuple[int, float, float]] = deque(maxlen=TRACK_POINTS)
        self.pose: tuple[float, ...] | None = None
        self.capture_ms = 0

    def add(self, capture_ms: int, pose: tuple[float, ...]) -> None:
        self.pose = pose
        self.capture_ms = capture_ms
        self.points.append((capture_ms, pose[0], pose[1]))

    def velocity(self) -> tuple[float, float]:
        """Least-squares slope of x and y over the detections in the window (m/s)."""
        since = self.capture_ms - TRACK_WINDOW_MS
        pts = [p for p in self.points if p[0] >= since]
        n = len(pts)
        if n < 2:
            return 0.0, 0.0
        # Sums in one loop each, left to right from 0: what sum() adds, bit for bit.
        st, sx, sy = 0, 0.0, 0.0
        for t, x, y in pts:
            st += t
            sx += x
            sy += y
        tm, xm, ym = st / n, sx / n, sy / n
        stt = sxt = syt = 0.0
        for t, x, y in pts:
            dt = t - tm
            stt += dt ** 2
            sxt += dt * (x - xm)
            syt += dt * (y - ym)
        if stt <= 0.0:
            return 0.0, 0.0
        return sxt / stt * 1000.0, syt / stt * 1000.0


@mypyc_attr(serializable=True)  # compiled: pickles without calling __init__
class VisionTracker:
    """The team servers' shared memory of the vision feed (each team sees the same camera)."""

    def __init__(self, n_robots: int) -> None:
        self.n_robots = n_robots
        self.reset()

    def reset(self) -> None:
        self.robots = [_Track() for _ in range(self.n_robots)]
        self.ball = _Track()
        self.frames = 0

    def on_frame(self, frame: VisionFrame) -> None:
        self.frames += 1
        for track, pose in zip(self.robots, frame.robots, strict=True):
            if pose is not None:
                track.add(frame.capture_ms, pose)
        if frame.ball is not None:
            self.ball.add(frame.capture_ms, frame.ball)


# --- the observation -----------------------------------------------------------------------
@mypyc_attr(serializable=True)  # compiled: pickles without calling __init__
class ObservationBuilder:
    """Builds each agent's vector from one snapshot of what the team servers know.

    :meth:`snapshot` gathers, once per env step and in the world frame, every
    robot's status row (x, y, cos θ, sin θ, possession, age) and every tracked
    object's vision row (x, y, cos θ, sin θ, vx, vy, age; the ball's last); an
    object never seen reads as zeros and ``AGE_CAP``. :meth:`build` turns those
    into one agent's vector: the turn by π into the yellow frame flips the sign
    of every entry but the ages and flags.
    """

    def __init__(self, field: FieldLayout) -> None:
        self.low, self.high = observation_bounds(field)

    @staticmethod
    def snapshot(statuses: list[tuple[Pose | None, bool, float]], tracker: VisionTracker,
                 now_ms: int) -> tuple[list[tuple[float, ...]], list[tuple[float, ...]]]:
        """``statuses[i]``: robot i's (fused world pose or None, possession, age s).

        Rows of Python floats, not arrays: a few dozen numbers, where numpy's cost per call
        is most of the work; the arithmetic is the same, operation for operation."""
        status: list[tuple[float, ...]] = []
        for pose, possession, age in statuses:
            if pose is None:
                status.append((0.0, 0.0, 0.0, 0.0, 0.0, AGE_CAP))
            else:
                x, y, theta = pose
                status.append((x, y, math.cos(theta), math.sin(theta), float(possession), age))
        vision: list[tuple[float, ...]] = []
        for track in (*tracker.robots, tracker.ball):
            seen = track.pose
            if seen is None:
                vision.append((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, AGE_CAP))
                continue
            vx, vy = track.velocity()
            theta = seen[2] if len(seen) > 2 else 0.0
            vision.append((seen[0], seen[1], math.cos(theta), math.sin(theta), vx, vy,
                           (now_ms - track.capture_ms) / 1000.0))
        return status, vision

    @staticmethod
    def pool(sign: float, snapshot: tuple[list[tuple[float, ...]], list[tuple[float, ...]]],
             goals: tuple[int, int], time_left: float,
             since_restart: float = AGE_CAP) -> list[float]:
        """Every value one team's vectors take, in its frame (``sign``: +1 blue, −1 yellow):
        each status row, then each vision row (the ball's last), each entry signed but the
        ages and flags, then the goals (for, against), the time left and the time since the
        restart. :meth:`picks` says where each entry of an agent's vector comes from."""
        status, vision = snapshot
        pool: list[float] = []
        for x, y, c, s, possession, age in status:
            pool += (sign * x, sign * y, sign * c, sign * s, possession, age)
        for x, y, c, s, vx, vy, age in vision:
            pool += (sign * x, sign * y, sign * c, sign * s, sign * vx, sign * vy, age)
        pool += (float(goals[0]), float(goals[1]), time_left, since_restart)
        return pool

    @staticmethod
    def picks(me: int, mate: int, opponents: tuple[int, int], n_robots: int) -> list[int]:
        """Where each entry of robot ``me``'s vector (OBSERVATION_FIELDS' order) lies in its
        team's :meth:`pool` of ``n_robots`` status rows and ``n_robots + 1`` vision rows."""
        vision = STATUS_ROW * n_robots
        ball = vision + VISION_ROW * n_robots
        rest = ball + VISION_ROW
        at: list[int] = []
        for k in (me, mate):
            at += range(STATUS_ROW * k, STATUS_ROW * (k + 1))
        at += (ball, ball + 1, ball + 4, ball + 5, ball + 6)  # x, y, vx, vy, age
        for k in (me, mate, *opponents):
            at += range(vision + VISION_ROW * k, vision + VISION_ROW * (k + 1))
        at += range(rest, rest + 4)
        return at

    def build_many(self, pools: list[float], picks: np.ndarray) -> np.ndarray:
        """The vectors of several agents at once, a row each: ``picks`` (agents, OBS_SIZE)
        indexes ``pools``, the teams' pools (:meth:`pool`) one after another. One array and
        one clip for all of them, where each agent's own would cost numpy's calls again."""
        obs = np.array(pools, dtype=np.float32)[picks]
        clip_ufunc(obs, self.low, self.high, out=obs)  # np.clip's ufunc, without its wrappers
        return obs

    def build(self, sign: float, me: int, mate: int, opponents: tuple[int, int],
              snapshot: tuple[list[tuple[float, ...]], list[tuple[float, ...]]],
              goals: tuple[int, int], time_left: float,
              since_restart: float = AGE_CAP) -> np.ndarray:
        """One agent's vector; ``sign`` is the team's (+1 blue, −1 yellow)."""
        pool = self.pool(sign, snapshot, goals, time_left, since_restart)
        at = np.array(self.picks(me, mate, opponents, len(snapshot[0])), dtype=np.intp)
        return self.build_many(pool, at.reshape(1, -1))[0]


@dataclass(init=False, unsafe_hash=True)
class ObservedRobot(Record):
    """A robot as one team server sees it, in that team's frame."""

    x: Final[float]
    y: Final[float]
    theta: Final[float]
    vx: Final[float]
    vy: Final[float]
    age: Final[float]  # s since the information was captured (AGE_CAP: never)
    possession: Final[bool]  # own robots' status packets only

    def __init__(self, x: float, y: float, theta: float, vx: float = 0.0, vy: float = 0.0,
                 age: float = 0.0, possession: bool = False) -> None:
        self.x = x
        self.y = y
        self.theta = theta
        self.vx = vx
        self.vy = vy
        self.age = age
        self.possession = possession


@dataclass(init=False, unsafe_hash=True)
class TeamObservation(Record):
    """:data:`OBSERVATION_FIELDS` decoded, in the team frame (SI units)."""

    me: Final[ObservedRobot]  # from this robot's own status packet (fused pose)
    mate: Final[ObservedRobot]  # from the mate's status packet
    ball: Final[ObservedRobot]  # vision; theta is 0
    # the latest detections of me, mate, opp0, opp1
    vision: Final[tuple[ObservedRobot, ObservedRobot, ObservedRobot, ObservedRobot]]
    goals_for: Final[int]
    goals_against: Final[int]
    time_left: Final[float]  # fraction of the match
    since_restart: Final[float]  # s since the last kick-off or ball placement

    def __init__(self, me: ObservedRobot, mate: ObservedRobot, ball: ObservedRobot,
                 vision: tuple[ObservedRobot, ObservedRobot, ObservedRobot, ObservedRobot],
                 goals_for: int, goals_against: int, time_left: float,
                 since_restart: float = AGE_CAP) -> None:
        self.me = me
        self.mate = mate
        self.ball = ball
        self.vision = vision
        self.goals_for = goals_for
        self.goals_against = goals_against
        self.time_left = time_left
        self.since_restart = since_restart


def _status_at(who: str) -> tuple[int, int, int, int, int, int]:
    ix = OBS_INDEX
    return (ix[f"{who}_status_x"], ix[f"{who}_status_y"], ix[f"{who}_status_sin"],
            ix[f"{who}_status_cos"], ix[f"{who}_status_age"], ix[f"{who}_possession"])


def _vision_at(who: str) -> tuple[int, int, int, int, int, int, int]:
    ix = OBS_INDEX
    return (ix[f"{who}_vision_x"], ix[f"{who}_vision_y"], ix[f"{who}_vision_sin"],
            ix[f"{who}_vision_cos"], ix[f"{who}_vision_vx"], ix[f"{who}_vision_vy"],
            ix[f"{who}_vision_age"])


# Where decode_observation reads each robot's fields, worked out once from OBS_INDEX.
_DECODE_STATUS = (_status_at("self"), _status_at("mate"))
_DECODE_VISION = tuple(_vision_at(who) for who in ("self", "mate", "opp0", "opp1"))
_DECODE_BALL = tuple(OBS_INDEX[k] for k in ("ball_x", "ball_y", "ball_vx", "ball_vy",
                                             "ball_age"))
_DECODE_REST = tuple(OBS_INDEX[k] for k in ("goals_for", "goals_against", "time_left",
                                             "since_restart"))


def decode_observation(obs: np.ndarray) -> TeamObservation:
    """Read an observation vector back into named quantities (what scripted agents use).

    On Python floats (the vector's float32 entries widened to float64, as numpy's
    ``asarray(obs, float64)`` does): a scripted team decodes every robot's vector at every
    decision, and numpy's scalar indexing costs more than the arithmetic."""
    a = np.asarray(obs, dtype=np.float64)
    if a.shape != (OBS_SIZE,):
        raise ValueError(f"an observation has shape ({OBS_SIZE},), got {a.shape}")
    o = a.tolist()
    atan2 = math.atan2
    me, mate = (ObservedRobot(o[x], o[y], atan2(o[s], o[c]), age=o[age],
                              possession=o[held] > 0.5)
                for x, y, s, c, age, held in _DECODE_STATUS)
    seen_me, seen_mate, seen_opp0, seen_opp1 = (
        ObservedRobot(o[x], o[y], atan2(o[s], o[c]), o[vx], o[vy], o[age])
        for x, y, s, c, vx, vy, age in _DECODE_VISION)
    bx, by, bvx, bvy, bage = _DECODE_BALL
    goals_for, goals_against, time_left, since_restart = _DECODE_REST
    return TeamObservation(
        me=me, mate=mate, ball=ObservedRobot(o[bx], o[by], 0.0, o[bvx], o[bvy], o[bage]),
        vision=(seen_me, seen_mate, seen_opp0, seen_opp1),
        goals_for=int(round(o[goals_for])), goals_against=int(round(o[goals_against])),
        time_left=o[time_left], since_restart=o[since_restart],
    )


# --- the action ----------------------------------------------------------------------------
KICK_CHOICES = ("none", "on_ball", "now")
ACTION_FIELDS = (
    ("target_x", "target x (team frame), or Δx with relative targets; scaled to the half length"),
    ("target_y", "target y (team frame), or Δy; scaled to the half width"),
    ("target_theta", "target heading / π (team frame), or Δθ / π"),
    ("kick", "< −1/3: no kick (cancels an armed one); < 1/3: kick when the ball is in the "
             "mouth; else: kick now"),
    ("kick_force", "kick level 1..9, linear over [−1, 1]"),
    ("dribbler", "> 0: dribbler on"),
)
ACTION_SIZE = len(ACTION_FIELDS)


@dataclass(init=False, unsafe_hash=True)
class TeamCommand(Record):
    """An action decoded: what the team server sends one robot (team frame, SI)."""

    x: Final[float]
    y: Final[float]
    theta: Final[float]
    kick: Final[str]  # one of KICK_CHOICES
    kick_force: Final[int]  # 1..9
    dribbler: Final[bool]

    def __init__(self, x: float, y: float, theta: float, kick: str = "none",
                 kick_force: int = 9, dribbler: bool = False) -> None:
        self.x = x
        self.y = y
        self.theta = theta
        self.kick = kick
        self.kick_force = kick_force
        self.dribbler = dribbler



@mypyc_attr(serializable=True)  # compiled: pickles without calling __init__
class ActionCodec:
    """``Box(-1, 1, (6,))`` ⇄ :class:`TeamCommand`.

    Absolute targets scale x to ±``field.half_length`` and y to ±``half_width``;
    relative ones (``relative=True``) scale both to ±``reach`` metres of offset
    from the robot's own known pose, and θ to an offset of ±π.
    """

    def __init__(self, field: FieldLayout, relative: bool = False, reach: float = 1.0) -> None:
        if not reach > 0:
            raise ValueError(f"ActionCodec reach must be > 0 (got {reach!r})")
        if not isinstance(relative, bool | np.bool_):
            raise ValueError(f"ActionCodec relative must be true or false (got {relative!r})")
        self.relative = bool(relative)
        self.reach = float(reach) if relative else None  # m; None for absolute targets
        self.scale_x = reach if relative else field.half_length
        self.scale_y = reach if relative else field.half_width

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ActionCodec):
            return NotImplemented
        return (self.relative, self.scale_x, self.scale_y) == (other.relative, other.scale_x,
                                                               other.scale_y)

    def __hash__(self) -> int:
        return hash((self.relative, self.scale_x, self.scale_y))

    def __repr__(self) -> str:
        if self.relative:
            return f"ActionCodec(relative, reach={self.reach} m)"
        return f"ActionCodec(absolute, ±{self.scale_x} m × ±{self.scale_y} m)"

    def decode(self, action: np.ndarray) -> TeamCommand:
        # Each value clipped to [−1, 1] as np.clip does (−0.0 stays −0.0), on Python floats:
        # for six numbers, numpy's call costs more than the comparisons.
        x, y, theta, k, force, dribbler = [  # a list: a generator resumes once per value
            -1.0 if v < -1.0 else 1.0 if v > 1.0 else float(v)
            for v in np.asarray(action, dtype=np.float64).tolist()]
        kick = KICK_CHOICES[0 if k < -1 / 3 else 1 if k < 1 / 3 else 2]
        return TeamCommand(x * self.scale_x, y * self.scale_y, theta * math.pi, kick,
                           int(round(1 + (force + 1) * 4)), dribbler > 0)

    def encode_absolute(self, command: TeamCommand, own_pose: Pose) -> np.ndarray:
        """The action for an absolute team-frame target, whichever mode the codec is in:
        with relative targets it becomes an offset from ``own_pose`` (the robot's
        pose in its last status packet, team frame, as the env uses it)."""
        if self.relative:
            x, y, theta = own_pose
            command = TeamCommand(command.x - x, command.y - y,
                                  _remainder(command.theta - theta, 2 * math.pi),
                                  command.kick, command.kick_force, command.dribbler)
        return self.encode(command)

    def encode(self, command: TeamCommand) -> np.ndarray:
        """The action that decodes to ``command`` (targets clipped to the scaled range)."""
        if command.kick not in KICK_CHOICES:
            raise ValueError(f"kick must be one of {KICK_CHOICES} (got {command.kick!r})")
        if not 1 <= command.kick_force <= 9:
            raise ValueError(f"kick_force must be 1..9 (got {command.kick_force!r})")
        theta = _remainder(command.theta, 2 * math.pi) / math.pi
        a = np.array([command.x / self.scale_x, command.y / self.scale_y, theta,
                      (-1.0, 0.0, 1.0)[KICK_CHOICES.index(command.kick)],
                      (command.kick_force - 1) / 4 - 1, 1.0 if command.dribbler else -1.0],
                     dtype=np.float32)
        return clip_ufunc(a, -1.0, 1.0, out=a)  # np.clip's ufunc, without its wrappers
