"""What our two robots do under each game-controller command, and the score and restarts
the team policy sees: the field team server's side of the SSL rules.

:func:`team_orders` is the rule table, pure: from the newest ``GameState``
(``fieldlink.game_controller``) it gives each of the team's robots an :class:`Order`:

- no message heard yet: halt (no referee, no play; ``--no-referee`` plays without one);
- HALT: halt, stop at once and hold (the stop is written at once, not at the next decision);
- STOP, TIMEOUT_*, GOAL_*: stop, the policy's targets kept slow (≤ 1.5 m/s) and 0.5 m clear
  of the ball;
- BALL_PLACEMENT_*: stop, also clear of the line from the ball to the designated position
  (we do not place the ball: a person, or the other team, does);
- PREPARE_KICKOFF_*: to the env's kick-off formation (``teamserver.formation``), slowly; our kicker
  may come up to the ball;
- PREPARE_PENALTY_*: kicking, the kicker 0.25 m behind the ball and the mate 1.2 m behind
  it; defending, the keeper on our goal line and the mate 1.2 m behind the ball;
- NORMAL_START: the kicking team plays; the other holds its places until the ball is in
  play (moved 0.05 m);
- FORCE_START: play;
- DIRECT_FREE_*, INDIRECT_FREE_*: the kicking team plays; the other stops until the ball is
  in play.

Cards: each red card, and each yellow card with time left, takes one of our two robots off
(robot ``_1`` first, then ``_0``): it drives slowly to its parking place outside our
touch line by the halfway line (where SSL robots leave the field) and holds there,
whatever the policy says, until the yellow card's time is up (a red card: the rest of the
match). HALT halts parked robots too.

"Slow" is done with the target: it is kept within :data:`STOP_REACH` of the robot, and
the firmware's position loop (P of 2.3 1/s, ``controllers.config.TRANSLATION_GAINS``)
makes at most 1.35 m/s of that. The ball handling is off in every mode but play.

:class:`RefereedPlay` is what a ``fieldlink.field_team.FieldTeamServer`` calls: it polls
the receiver, carries out the orders on the clients at once when a command arrives and
after every decision, and gives the observation its score (``goals_for``,
``goals_against``), its ``since_restart`` (since the last NORMAL_START, FORCE_START or free
kick: the moments play restarts, as the simulator's kick-offs and ball placements) and its
``time_left`` (the stage's time left, as a fraction of the most seen in that stage).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from controllers.config import TRANSLATION_GAINS
from controllers.packet_types import KICK_NONE
from controllers.packets import encode_command
from fieldlink.field_team import stop_command, stop_pose
from fieldlink.game_controller import GameControllerReceiver, GameState
from teamserver.field import FieldLayout
from teamserver.formation import Formations
from teamserver.team_frame import Pose, from_team_frame, other_team, to_team_frame

STOP_SPEED = 1.5  # m/s; SSL rules: the most a robot may move at during STOP
STOP_BALL_DISTANCE = 0.5  # m; SSL rules: robots keep this far from the ball during STOP
ROBOT_RADIUS = 0.09  # m; the U-bot's body (ubot_env.params.RobotParams), SSL's 0.18 m limit
# m, centre to ball: the rule's 0.5 m from the body, plus 0.06 m for vision noise and braking
STOP_CLEARANCE = STOP_BALL_DISTANCE + ROBOT_RADIUS + 0.06
# m; the target is never farther from the robot while slow: the position loop's P makes
# kp · reach = 1.35 m/s of it, 90 % of STOP_SPEED.
STOP_REACH = 0.9 * STOP_SPEED / TRANSLATION_GAINS.kp
IN_PLAY_DISTANCE = 0.05  # m; SSL rules: a free kick or kick-off is taken once the ball moved this
PENALTY_BEHIND = 1.2  # m; SSL rules want the others 1 m behind the ball; 0.2 m to spare (ours)
PARK_X = (-0.4, -0.7)  # m, team frame: robot _0's and _1's parking places by the halfway line
RESTARTS = ("NORMAL_START", "FORCE_START", "DIRECT_FREE_BLUE", "DIRECT_FREE_YELLOW",
            "INDIRECT_FREE_BLUE", "INDIRECT_FREE_YELLOW")  # play restarts (since_restart)
MODES = ("play", "halt", "stop", "move")


@dataclass(frozen=True)
class Order:
    """What one robot does: ``play`` (the policy drives), ``halt`` (stop at once, hold),
    ``stop`` (the policy's target, slow and clear of the ball) or ``move`` (to ``pose``,
    world frame, slow and clear of the ball unless ``near_ball``)."""

    mode: str
    pose: Pose | None = None
    near_ball: bool = False
    parked: bool = False  # taken off by a card


PLAY, HALT, STOP = Order("play"), Order("halt"), Order("stop")


def _team_of(command: str) -> str:
    return command.rsplit("_", 1)[1].lower()


def restart_poses(kind: str, kicking: bool, team: str, ball: tuple[float, float] | None,
                  field: FieldLayout, rules: Formations) -> tuple[Order, Order] | None:
    """Where ``team``'s robots stand for a kick-off or a penalty (world poses), or None
    (a penalty with no ball seen: they stop where they are)."""
    if kind == "KICKOFF":
        formation = rules.kicking_formation if kicking else rules.defending_formation
        return tuple(Order("move", from_team_frame(team, *pose), near_ball=kicking and k == 0)
                     for k, pose in enumerate(formation))
    if ball is None:
        return None
    bx, by, _ = to_team_frame(team, ball[0], ball[1], 0.0)
    if kicking:  # we kick toward +x (team frame)
        poses = ((bx + rules.kicking_formation[0][0], by, 0.0),
                 (bx - PENALTY_BEHIND, rules.kicking_formation[1][1], 0.0))
    else:  # our keeper on our goal line; the mate behind the ball, away from our goal
        poses = ((-field.half_length + ROBOT_RADIUS, 0.0, 0.0),
                 (min(bx + PENALTY_BEHIND, field.half_length - ROBOT_RADIUS),
                  rules.defending_formation[1][1], math.pi))
    return tuple(Order("move", from_team_frame(team, *pose), near_ball=kicking and k == 0)
                 for k, pose in enumerate(poses))


def park_pose(k: int, team: str, field: FieldLayout) -> Pose:
    """Robot ``_k``'s parking place: outside our touch line (team frame −y), in the
    boundary by the halfway line, facing the field."""
    return from_team_frame(team, PARK_X[k], -(field.half_width + field.boundary_width / 2),
                           math.pi / 2)


def robots_off(state: GameState, team: str, robots: int = 2) -> int:
    """How many of our ``robots`` the cards in force take off the field."""
    info = state.team(team)
    off = info.cards_in_force
    if info.max_allowed_bots is not None:
        off = max(off, robots - info.max_allowed_bots)
    return min(robots, off)


def team_orders(state: GameState | None, team: str, prepared: tuple[str, str] | None,
                ball: tuple[float, float] | None, in_play: bool, field: FieldLayout,
                rules: Formations) -> tuple[Order, Order]:
    """The orders for ``team``'s robots ``_0`` and ``_1`` (module table). ``prepared``: the
    restart a NORMAL_START takes, (``"KICKOFF"``/``"PENALTY"``, team), from the PREPARE
    command before it; ``in_play``: the ball has moved :data:`IN_PLAY_DISTANCE` since
    this command came."""
    if state is None or state.command == "HALT":
        return HALT, HALT
    command = state.command
    orders: tuple[Order, Order]
    if command == "FORCE_START":
        orders = PLAY, PLAY
    elif command == "NORMAL_START":
        if prepared is None or prepared[1] == team or in_play:
            orders = PLAY, PLAY
        else:
            orders = restart_poses(prepared[0], False, team, ball, field, rules) or (STOP, STOP)
    elif command.startswith(("DIRECT_FREE_", "INDIRECT_FREE_")):
        orders = (PLAY, PLAY) if _team_of(command) == team or in_play else (STOP, STOP)
    elif command.startswith("PREPARE_"):
        kind = command.split("_")[1]
        orders = restart_poses(kind, _team_of(command) == team, team, ball, field,
                               rules) or (STOP, STOP)
    else:  # STOP, BALL_PLACEMENT_*, TIMEOUT_*, GOAL_*
        orders = STOP, STOP
    off = robots_off(state, team)
    out = list(orders)
    for k in (1, 0)[:off]:
        out[k] = Order("move", park_pose(k, team, field), parked=True)
    return out[0], out[1]


# --- slow, and clear of the ball ------------------------------------------------------------
def _closest_on_segment(p: tuple[float, float], a: tuple[float, float],
                        b: tuple[float, float]) -> tuple[float, float]:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy)
                                                  / length2))
    return ax + t * dx, ay + t * dy


def clear_of(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float],
             clearance: float, away_from: tuple[float, float]) -> tuple[float, float]:
    """``p``, pushed out to ``clearance`` from the segment a–b (a point where a == b);
    a point on the segment itself goes out toward ``away_from``."""
    q = _closest_on_segment(p, a, b)
    dx, dy = p[0] - q[0], p[1] - q[1]
    d = math.hypot(dx, dy)
    if d >= clearance:
        return p
    if d < 1e-9:
        dx, dy = away_from[0] - q[0], away_from[1] - q[1]
        d = math.hypot(dx, dy)
        if d < 1e-9:
            dx, dy, d = 0.0, 1.0, 1.0
    return q[0] + dx / d * clearance, q[1] + dy / d * clearance


def slow_target(here: Pose, want: Pose, zone: tuple[tuple[float, float],
                                                    tuple[float, float]] | None,
                field: FieldLayout, reach: float = STOP_REACH,
                clearance: float = STOP_CLEARANCE) -> Pose:
    """The target a slow robot at ``here`` is given on its way to ``want`` (world poses):
    clear of the ``zone`` (the ball, or the ball and a placement's designated position),
    no farther than ``reach`` from the robot, inside the walls."""
    x, y = want[0], want[1]
    if zone is not None:
        x, y = clear_of((x, y), *zone, clearance, (here[0], here[1]))
    dx, dy = x - here[0], y - here[1]
    d = math.hypot(dx, dy)
    if d > reach:
        x, y = here[0] + dx / d * reach, here[1] + dy / d * reach
    if zone is not None:
        x, y = clear_of((x, y), *zone, clearance, (here[0], here[1]))
    hx = field.wall_half_length - ROBOT_RADIUS
    hy = field.wall_half_width - ROBOT_RADIUS
    return max(-hx, min(hx, x)), max(-hy, min(hy, y)), want[2]


# --- the team server's side -----------------------------------------------------------------
@dataclass
class OrderCounters:
    decisions: dict[str, int] = field(default_factory=dict)  # robot-decisions per mode
    parked: int = 0  # robot-decisions spent parked by a card
    halts_written: int = 0  # stops written at once on a HALT


class RefereedPlay:
    """The game controller's commands carried out on a ``FieldTeamServer``'s clients.

    Args:
        receiver: the game controller's feed (``GameControllerReceiver``).
        team: the team the server plays.
        field: the field (default SSL 2013).
        rules: the kick-off formations (``teamserver.formation.Formations``; a
            ``ubot_env.referee.MatchRules`` will do: the env's).
    """

    def __init__(self, receiver: GameControllerReceiver, team: str,
                 field: FieldLayout | None = None, rules: Formations | None = None) -> None:
        self.receiver = receiver
        self.team = team
        self.field = field if field is not None else FieldLayout()
        self.rules = rules if rules is not None else Formations()
        self.prepared: tuple[str, str] | None = None
        self.counters = OrderCounters()
        self._counter: int | None = None
        self._ball_at_command: tuple[float, float] | None = None
        self._restart_ms: int | None = None
        self._halted: dict[str, Pose | None] = {}
        self._stage_length: dict[str, float] = {}

    @property
    def state(self) -> GameState | None:
        return self.receiver.state

    @property
    def heard(self) -> bool:
        return self.receiver.state is not None

    # --- what the server calls --------------------------------------------------------------
    def service(self, server, now_ms: int) -> None:
        """Take in the game controller's packets; on a new command, carry it out at once."""
        new = False
        for state in self.receiver.poll():
            if state.stage_time_left_s is not None:
                self._stage_length[state.stage] = max(self._stage_length.get(state.stage, 0.0),
                                                      state.stage_time_left_s)
            if state.command_counter != self._counter:
                self._counter = state.command_counter
                self._new_command(state, server, now_ms)
                new = True
        if new:
            self.enforce(server, urgent=True)

    def _new_command(self, state: GameState, server, now_ms: int) -> None:
        command = state.command
        if command.startswith("PREPARE_"):
            self.prepared = (command.split("_")[1], _team_of(command))
        elif command not in ("NORMAL_START", "HALT"):
            self.prepared = None
        if command in RESTARTS:
            self._restart_ms = now_ms
        self._ball_at_command = self._ball(server)

    @staticmethod
    def _ball(server) -> tuple[float, float] | None:
        pose = server.tracker.ball.pose
        return None if pose is None else (pose[0], pose[1])

    def in_play(self, server) -> bool:
        ball, then = self._ball(server), self._ball_at_command
        return ball is not None and then is not None and math.dist(ball, then) \
            >= IN_PLAY_DISTANCE

    def orders(self, server) -> tuple[Order, Order]:
        return team_orders(self.state, self.team, self.prepared, self._ball(server),
                           self.in_play(server), self.field, self.rules)

    def enforce(self, server, urgent: bool = False) -> tuple[Order, Order]:
        """Carry out the orders on the clients (after the policy's actions are applied:
        they stand only where the order is play). ``urgent``: a command just came; a robot
        newly halted gets its stop written now."""
        orders = self.orders(server)
        state = self.state
        zone = None
        ball = self._ball(server)
        if ball is not None:
            end = ball
            if state is not None and state.command.startswith("BALL_PLACEMENT") \
                    and state.designated_position is not None:
                end = state.designated_position
            zone = (ball, end)
        for agent, order in zip(server.agents, orders, strict=True):
            client = server.clients[agent]
            if not urgent:
                self.counters.decisions[order.mode] = \
                    self.counters.decisions.get(order.mode, 0) + 1
                self.counters.parked += order.parked
            if order.mode != "halt":
                self._halted.pop(agent, None)
            if order.mode == "play":
                continue
            intent = client.ball
            if intent.dribbler or intent.kick_force or intent.kick_command != KICK_NONE:
                client.set_ball(dribbler=0, kick_force=0, kick="none")
            if order.mode == "halt":
                if agent not in self._halted:
                    self._halted[agent] = stop_pose(client)
                    if urgent:
                        client.send_raw(encode_command(stop_command(client)))
                        self.counters.halts_written += 1
                pose = self._halted[agent]
                if pose is None:
                    client.clear_target()
                else:
                    client.set_target(*pose)
                continue
            here = stop_pose(client)
            want = order.pose if order.pose is not None else client.target
            if here is None or want is None:
                continue  # nothing known of the robot yet: it holds its last target
            target = slow_target(here, want, None if order.near_ball else zone, self.field)
            client.set_target(*target)
        return orders

    # --- what the policy sees ---------------------------------------------------------------
    def goals(self, team: str) -> tuple[int, int]:
        """(for ``team``, against), by the game controller (0–0 until it has spoken)."""
        state = self.state
        if state is None:
            return 0, 0
        return state.team(team).score, state.team(other_team(team)).score

    def since_restart_s(self, now_ms: int) -> float | None:
        """s since play last restarted (None: not yet)."""
        return None if self._restart_ms is None else (now_ms - self._restart_ms) / 1000.0

    def time_left(self, default: float) -> float:
        """The stage's time left as a fraction of the most seen in it; ``default`` in a
        stage without a clock."""
        state = self.state
        if state is None or state.stage_time_left_s is None:
            return default
        length = self._stage_length.get(state.stage, 0.0)
        if length <= 0:
            return 0.0
        return max(0.0, min(1.0, state.stage_time_left_s / length))

    def report(self) -> dict:
        """What the game controller said and what it made the team do (JSON-ready)."""
        c = self.receiver.counters
        state = self.state
        return {
            "datagrams": c.datagrams, "accepted": c.accepted, "bad": c.bad,
            "dropped": dict(c.dropped), "receive_errors": c.receive_errors,
            "source_changes": c.source_changes, "commands": dict(c.commands),
            "heard": state is not None,
            "stage": state.stage if state else None,
            "command": state.command if state else None,
            "score": list(state.score) if state else [0, 0],
            "cards_in_force": ({t: state.team(t).cards_in_force for t in ("blue", "yellow")}
                               if state else {}),
            "orders": dict(self.counters.decisions), "parked": self.counters.parked,
            "halts_written": self.counters.halts_written,
        }
