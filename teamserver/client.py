"""The team server's side of one robot's link: what a strategy uses to drive a U-bot.

A strategy says what it wants — a target pose, a kick, a dribbler speed — and
:class:`RobotClient` turns that into the paper's command packets, exactly as a
real team server would: every packet carries the newest vision pose of the
robot and its age (Sec. 3.2, so the robot can fuse it at the past moment),
packets go out at the command rate (60/s in the paper) and only when the
radio has room, and status packets coming back are parsed into
:attr:`RobotClient.status`. It knows nothing of the simulator: it reads and
writes bytes through a :class:`Transport`, which is a link end in the
simulator and a serial port on the field.

Ball handling is sent only when it changes, and repeated until a status
packet echoes it back: a kick is carried out once, and a kick-on-ball stays
armed, since a command without the ball-handling part leaves them alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final, Protocol

from mypy_extensions import mypyc_attr

from controllers.link import FrameParser
from controllers.packets import (
    KICK_NONE,
    KICK_NOW,
    KICK_ON_BALL,
    MAX_AGE_MS,
    VALID_BALL,
    VALID_TARGET,
    VALID_VISION,
    StatusPacket,
    encode_command_fields,
)
from controllers.tuning_client import TuningClient
from teamserver.ball_intent import BallIntent  # noqa: F401 - re-exported
from teamserver.observation import TeamCommand
from teamserver.team_frame import from_team_frame, to_team_frame

KICK_WHEN = {"now": KICK_NOW, "on_ball": KICK_ON_BALL}
# ms; the one-way latency a client adds to vision ages when it is told none: the simulated
# default link's (``ubot_env.link_params.LinkParams().expected_latency_ms``, HC-05-class SPP:
# 10 ms + half of its 0-20 ms jitter + 3 ms for a 37-byte command at 115200 baud; a test
# checks the two agree)
DEFAULT_LINK_LATENCY_MS: Final = 23
BALL_RESEND_MS: Final = 100  # ms; several status round trips (20 ms period + two link latencies)


class Transport(Protocol):
    """A byte pipe to one robot, as the team server sees it."""

    def write(self, data: bytes) -> None: ...

    def read(self) -> bytes: ...

    def ready(self) -> bool:
        """Whether a write now would go out at once rather than queue."""
        ...


@mypyc_attr(serializable=True)  # pickles without calling __init__
class NativeTransport:
    """``Transport`` as a base class, for transports that mypyc compiles beside the client
    (the simulator's ``ubot_env.arena.LinkEnd``): the compiled client calls a subclass's
    methods natively, where a call through the Protocol goes by name through the
    interpreter's machinery (a client makes two or three transport calls at every update,
    up to 500 updates a second). Any other ``Transport`` reaches the client wrapped by
    :func:`native_transport`, which calls it through; the behaviour is the same either way."""

    def write(self, data: bytes) -> None:
        raise NotImplementedError

    def read(self) -> bytes:
        raise NotImplementedError

    def ready(self) -> bool:
        raise NotImplementedError


@mypyc_attr(serializable=True)  # pickles without calling __init__
class _ThroughTransport(NativeTransport):
    """Any ``Transport`` (a serial port, a test fake) as a ``NativeTransport``: every call
    goes on to it unchanged."""

    __slots__ = ("transport",)

    def __init__(self, transport: Transport) -> None:
        self.transport = transport

    def write(self, data: bytes) -> None:
        self.transport.write(data)

    def read(self) -> bytes:
        return self.transport.read()

    def ready(self) -> bool:
        return self.transport.ready()


def native_transport(transport: Transport) -> NativeTransport:
    """``transport`` itself when it is a ``NativeTransport``, otherwise wrapped as one."""
    return transport if isinstance(transport, NativeTransport) else _ThroughTransport(transport)


@mypyc_attr(serializable=True)  # pickles without calling __init__
@dataclass
class ClientCounters:
    commands_sent: int = 0
    commands_skipped_busy: int = 0  # a command was due but the radio was still busy
    statuses: int = 0
    ball_resends: int = 0


@mypyc_attr(serializable=True)  # pickles without calling __init__
class RobotClient:
    """Drives one robot over its link.

    Args:
        robot_id: the robot's vision id.
        transport: its byte pipe.
        command_rate: commands per second (the paper: up to 60).
        link_latency_ms: the radio's expected one-way latency, added to each
            vision age so the robot looks up the right moment in its log.

    ``next_command_ms`` (read-only) is when the next command is due: until then, and
    while nothing comes back, :meth:`update` does nothing, so a caller that knows its
    transport has nothing to read may skip the call.
    """

    def __init__(self, robot_id: int, transport: Transport, command_rate: int = 60,
                 link_latency_ms: int = 0) -> None:
        if not isinstance(command_rate, int) or not 1 <= command_rate <= 1000:
            raise ValueError(f"command_rate must be an integer in 1..1000 (got {command_rate!r})")
        self.robot_id = robot_id
        self._transport = transport
        self._pipe = native_transport(transport)  # what the calls go through
        self.command_rate = command_rate
        self.link_latency_ms = link_latency_ms
        self.reset(0)

    @property
    def transport(self) -> Transport:
        """The byte pipe to the robot, as it was given."""
        return self._transport

    @transport.setter
    def transport(self, transport: Transport) -> None:
        self._transport = transport
        self._pipe = native_transport(transport)

    def reset(self, now_ms: int) -> None:
        """Forget everything about the last episode; the schedule restarts at ``now_ms``."""
        self.target: tuple[float, float, float] | None = None
        self.ball = BallIntent()
        self._ball_acked = BallIntent()  # what the robot's status packets echo
        self._ball_sent_ms: int | None = None  # when the current intent last went out
        self._neutral_first = False
        self.vision: tuple[float, float, float] | None = None  # newest detection
        self.vision_capture_ms = -(10**9)
        self.status: StatusPacket | None = None
        self.status_ms = -(10**9)
        self.tuning = TuningClient()  # online tuning replies (Sec. 3.3) land here
        self._epoch_ms = now_ms
        self._sent = 0
        self.next_command_ms = now_ms
        self.counters = ClientCounters()
        self.parser = FrameParser.for_team_server()

    # --- what the strategy says -------------------------------------------------------------
    def set_target(self, x: float, y: float, theta: float) -> None:
        for name, value in (("x", x), ("y", y), ("theta", theta)):
            if not math.isfinite(value):
                raise ValueError(f"robot {self.robot_id}: target {name} must be finite "
                                 f"(got {value!r})")
        self.target = (x, y, theta)

    def clear_target(self) -> None:
        """Stop sending a target: the robot finishes the last one and holds it (commands
        still carry vision). Needed during a tuning step test, which a target aborts."""
        self.target = None

    def send_raw(self, data: bytes) -> None:
        """Write other frames (tuning requests) on the same link, between commands."""
        self._pipe.write(data)

    def set_ball(self, dribbler: int | None = None, kick_force: int | None = None,
                 kick: str | None = None) -> None:
        """Change the ball handling: dribbler 0..9, and a kick ("now"/"on_ball") at a force."""
        intent = self.ball
        kick_command = intent.kick_command
        if kick is not None:
            if kick not in KICK_WHEN and kick != "none":
                raise ValueError(f"robot {self.robot_id}: kick must be 'now', 'on_ball' or "
                                 f"'none' (got {kick!r})")
            kick_command = KICK_WHEN.get(kick, KICK_NONE)
        new = BallIntent(
            kick_force=intent.kick_force if kick_force is None else kick_force,
            kick_command=kick_command,
            dribbler=intent.dribbler if dribbler is None else dribbler,
        )
        if kick is not None and kick != "none" and new == self._ball_acked:
            # The robot already echoes this very intent: cancel first, so the repeat is
            # seen as new (a status packet cannot tell two equal kicks apart).
            self._neutral_first = True
        self.ball = new
        self._ball_sent_ms = None

    # --- what the team server hears ---------------------------------------------------------
    def on_vision(self, capture_ms: int, pose: tuple[float, float, float] | None) -> None:
        """A vision frame's detection of this robot (None: not seen in that frame)."""
        if pose is not None and capture_ms >= self.vision_capture_ms:
            self.vision = pose
            self.vision_capture_ms = capture_ms

    @property
    def ball_pending(self) -> bool:
        """Whether the robot has yet to echo the current ball-handling intent."""
        return not _same_intent(self.ball, self._ball_acked)

    @property
    def possession(self) -> bool:
        return bool(self.status and self.status.possession)

    # --- the link -------------------------------------------------------------------------
    def update(self, now_ms: int) -> None:
        """Read what came back; send a command if one is due and the radio has room."""
        pipe = self._pipe
        data = pipe.read()
        for frame in self.parser.feed(data) if data else ():
            if isinstance(frame, StatusPacket):
                self.status = frame
                self.status_ms = now_ms
                self.counters.statuses += 1
                self._ball_acked = self._echoed(frame)
            else:
                self.tuning.handle(frame)
        if now_ms < self.next_command_ms:
            return
        if not pipe.ready():
            self.counters.commands_skipped_busy += 1
            return
        self._sent += 1
        # Integer schedule: command k goes at epoch + floor(k·1000/rate) ms.
        self.next_command_ms = self._epoch_ms + self._sent * 1000 // self.command_rate
        while self.next_command_ms <= now_ms:
            self._sent += 1
            self.next_command_ms = self._epoch_ms + self._sent * 1000 // self.command_rate
        pipe.write(self._command(now_ms))
        self.counters.commands_sent += 1

    def _echoed(self, status: StatusPacket) -> BallIntent:
        """The ball handling a status packet echoes: the current intent itself when equal
        (then _command and ball_pending compare by identity first), else an equal copy."""
        force, kick, dribbler = status.kick_force, status.kick_command, status.dribbler
        for intent in (self.ball, self._ball_acked):
            if (force == intent.kick_force and kick == intent.kick_command
                    and dribbler == intent.dribbler):
                return intent
        return BallIntent(force, kick, dribbler)

    def _command(self, now_ms: int) -> bytes:
        """The command packet due now: the target, the newest vision pose and its age, and
        the ball handling while it waits for its echo (the fields of a CommandPacket,
        encoded without building one)."""
        validity = 0
        tx = ty = tth = 0.0
        if self.target is not None:
            tx, ty, tth = self.target
            validity = VALID_TARGET
        vx = vy = vth = vision_age = 0.0
        age = now_ms - self.vision_capture_ms + self.link_latency_ms
        if self.vision is not None and 0 <= age <= MAX_AGE_MS:
            vx, vy, vth = self.vision
            vision_age = age / 1000.0
            validity |= VALID_VISION
        kick_force, kick_command, dribbler = 0, KICK_NONE, 0
        intent = self.ball
        if self._neutral_first:
            if self._ball_acked.kick_command == KICK_NONE:
                self._neutral_first = False
                self._ball_sent_ms = None
            else:
                intent = BallIntent(0, KICK_NONE, self.ball.dribbler)
        sent = self._ball_sent_ms
        acked = self._ball_acked
        # Resend only after a round trip's wait, so one kick is never sent twice.
        if (not _same_intent(intent, acked)
                and (sent is None or now_ms >= sent + BALL_RESEND_MS)):
            if sent is not None:
                self.counters.ball_resends += 1
            kick_force, kick_command, dribbler = (
                intent.kick_force, intent.kick_command, intent.dribbler)
            validity |= VALID_BALL
            self._ball_sent_ms = now_ms
        return encode_command_fields(tx, ty, tth, vx, vy, vth, vision_age, kick_force,
                                     kick_command, dribbler, validity)


def _same_intent(a: BallIntent, b: BallIntent) -> bool:
    """``a == b`` (BallIntent's dataclass equality, field by field) without its
    interpreted ``__eq__``: the client compares intents at every command."""
    return a is b or (a.kick_force == b.kick_force and a.kick_command == b.kick_command
                      and a.dribbler == b.dribbler)


def apply_command(client: RobotClient, team: str, command: TeamCommand, relative: bool,
                  dribbler_level: int, saw_ball: bool) -> bool:
    """Drive ``client`` by one decoded action (team frame), as the 2v2 env and the field's
    team server both do; returns the new "has had the ball since armed" flag.

    Targets go out in the world frame; relative targets are offsets from the pose in
    the robot's last status (held until one has arrived). Ball handling is sent only
    when it changes: "now" once per decision unless a kick is still in flight,
    "on_ball" re-armed after the robot had the ball and lost it (it has kicked).
    """
    x, y, theta = command.x, command.y, command.theta
    known = client.status
    if not relative:
        client.set_target(*from_team_frame(team, x, y, theta))
    elif known is not None:
        bx, by, bt = to_team_frame(team, known.x, known.y, known.theta)
        client.set_target(*from_team_frame(team, bx + x, by + y, bt + theta))
    # else: relative, and no pose known yet: hold
    dribbler = dribbler_level if command.dribbler else 0
    intent = client.ball
    if command.kick == "none":
        if intent.kick_command != KICK_NONE or intent.dribbler != dribbler:
            client.set_ball(dribbler=dribbler, kick_force=0, kick="none")
    elif command.kick == "now":
        if not (intent.kick_command == KICK_NOW and client.ball_pending):
            client.set_ball(dribbler=dribbler, kick_force=command.kick_force, kick="now")
    else:
        # intent != BallIntent(command.kick_force, KICK_ON_BALL, dribbler), without building
        # one (a force BallIntent refuses goes to set_ball, which raises as it did)
        if not (isinstance(command.kick_force, int) and intent.kick_force == command.kick_force
                and intent.kick_command == KICK_ON_BALL and intent.dribbler == dribbler):
            client.set_ball(dribbler=dribbler, kick_force=command.kick_force, kick="on_ball")
            return False
        if saw_ball and not client.possession and not client.ball_pending:
            client.set_ball(kick="on_ball")  # it has kicked (or lost the ball): re-arm
            return False
    return saw_ball
