"""The SSL game controller's Referee messages: codec, checks, a receiver and the game state.

Real SSL fields run the ssl-game-controller, which multicasts one ``Referee`` message per
UDP datagram to 224.5.23.1:10003 (the protocol's defaults), about ten times a second and
at once on each new command: the stage of the match and its time left, the current
command (HALT, STOP, kick-offs, free kicks, penalties, ball placement with its designated
position, ...), a counter of commands issued, and each team's score and cards. The
messages are ours (``ssl_gc_referee_message.proto``, names and numbers as upstream's
``proto/state/ssl_gc_referee_message.proto``); microseconds and millimetres exist only
inside them. Here:

- :func:`decode` and :func:`check_packet`: what a team server accepts. A datagram is dropped
  whole, for one of :data:`DROP_REASONS`, when it is not a Referee message, lacks a
  required field, names a command or stage the protocol does not have, or calls a ball
  placement without a designated position on the field. :class:`GameControllerReceiver`
  also drops a packet whose ``command_counter`` is behind the newest it took (stale or out
  of order; the same counter must repeat the same command) and one from another source
  than the game controller it follows (``source_identifier``, else the sender's address),
  until that one has been silent for :data:`SOURCE_TIMEOUT_S`.
- :class:`GameState`: the newest accepted message, in SI units and our world frame (blue
  attacks +x: with ``turned`` the designated position is turned by π, as vision is), with
  the time its command first arrived on the team server's clock.
- :func:`referee_packet` and :class:`GameControllerPublisher`: the other way, for a
  simulated field (``fieldlink.sim_game_controller``).

What the team does under each command is ``fieldlink.game_commands``; docs/field.md,
"The referee", has the whole story.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from google.protobuf import unknown_fields
from google.protobuf.message import DecodeError

from fieldlink import ssl_gc_referee_message_pb2 as pb
from fieldlink.ssl_vision import OFF_FIELD_MARGIN
from fieldlink.vision_udp import MAX_DATAGRAM, VisionAddress, open_listener, open_sender
from teamserver.field import FieldLayout

DEFAULT_GROUP = "224.5.23.1"  # the game controller's multicast group
DEFAULT_PORT = 10003  # its Referee message port
Referee = pb.Referee
COMMANDS = tuple(Referee.Command.keys())  # by number: COMMANDS[0] == "HALT"
STAGES = tuple(Referee.Stage.keys())
COUNTER_MODULUS = 2**32  # command_counter is a uint32 that wraps
# s; a source that has said nothing this long is given up, and the next good packet from
# any source starts afresh (ours: the game controller sends ten times a second).
SOURCE_TIMEOUT_S = 1.0
# Why a datagram was dropped, as the receiver counts them (the vision receiver's way).
DROP_REASONS = ("bad_protobuf", "missing_field", "unknown_command", "unknown_stage",
                "bad_position", "stale_counter", "other_source")
TEAM_FIELDS = ("name", "score", "red_cards", "yellow_cards", "timeouts", "timeout_time",
               "goalkeeper")  # TeamInfo's required fields


class GameControllerPacketError(ValueError):
    """A datagram a team server does not accept; ``reason`` is one of :data:`DROP_REASONS`."""

    def __init__(self, message: str, reason: str = "bad_protobuf") -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class GameControllerAddress(VisionAddress):
    """Where the game controller's messages go: group (or unicast address), port, and the
    interface multicast is joined and sent on."""

    host: str = DEFAULT_GROUP
    port: int = DEFAULT_PORT
    interface: str = "127.0.0.1"


# --- the wire -> ours ----------------------------------------------------------------------
def decode(data: bytes) -> pb.Referee:
    """A datagram's bytes to a Referee message; raises :class:`GameControllerPacketError`."""
    packet = pb.Referee()
    try:
        packet.ParseFromString(data)
    except DecodeError as exc:
        raise GameControllerPacketError(f"not a Referee message: {exc}") from None
    except Exception as exc:  # any datagram at all: whatever the parser makes of it, drop it
        raise GameControllerPacketError(f"not a Referee message: {type(exc).__name__}: "
                                        f"{exc}") from None
    if not packet.IsInitialized():
        # An enum value the protocol lacks lands among the unknown fields (proto2), and the
        # field reads as missing: say which it was.
        unknown = {f.field_number: f.data for f in unknown_fields.UnknownFieldSet(packet)}
        for number, name, reason in ((4, "command", "unknown_command"),
                                     (2, "stage", "unknown_stage")):
            if not packet.HasField(name) and number in unknown:
                raise GameControllerPacketError(f"Referee: unknown {name} {unknown[number]}",
                                                reason)
        raise GameControllerPacketError("Referee lacks required fields: "
                                        + ", ".join(packet.FindInitializationErrors()),
                                        "missing_field")
    return packet


def check_packet(packet: pb.Referee, field: FieldLayout | None = None) -> None:
    """Raise :class:`GameControllerPacketError` unless a team server on ``field`` (default:
    SSL 2013) should take ``packet`` in: a ball placement needs a finite designated
    position within the walls (plus vision's margin); any designated position sent must be."""
    field = field if field is not None else FieldLayout()
    command = COMMANDS[packet.command]
    if command.startswith("BALL_PLACEMENT") and not packet.HasField("designated_position"):
        raise GameControllerPacketError(f"Referee: {command} without a designated position",
                                        "bad_position")
    if packet.HasField("designated_position"):
        x, y = packet.designated_position.x / 1000.0, packet.designated_position.y / 1000.0
        reach_x = field.wall_half_length + OFF_FIELD_MARGIN
        reach_y = field.wall_half_width + OFF_FIELD_MARGIN
        if not (math.isfinite(x) and math.isfinite(y)) or abs(x) > reach_x \
                or abs(y) > reach_y:
            raise GameControllerPacketError(f"Referee: designated position ({x!r}, {y!r}) m "
                                            f"is not on the field", "bad_position")


@dataclass(frozen=True)
class TeamState:
    """One team's ``TeamInfo``, SI."""

    name: str = ""
    score: int = 0
    red_cards: int = 0
    yellow_cards: int = 0  # ever issued
    yellow_card_left_s: tuple[float, ...] = ()  # s left on each yellow card in force
    max_allowed_bots: int | None = None

    @property
    def cards_in_force(self) -> int:
        """Red cards plus yellow cards with time left: robots the team must do without."""
        return self.red_cards + sum(1 for t in self.yellow_card_left_s if t > 0)


@dataclass(frozen=True)
class GameState:
    """The newest accepted Referee message, SI and our world frame."""

    stage: str  # one of STAGES
    command: str  # one of COMMANDS
    command_counter: int
    command_ms: int  # the team server's clock when this command (its counter) first came
    received_ms: int  # ... and when this message came
    blue: TeamState
    yellow: TeamState
    stage_time_left_s: float | None = None
    next_command: str | None = None
    designated_position: tuple[float, float] | None = None  # m, our world frame
    blue_on_positive_half: bool | None = None
    source: str = ""

    def team(self, team: str) -> TeamState:
        return self.blue if team == "blue" else self.yellow

    @property
    def score(self) -> tuple[int, int]:
        """(blue, yellow)."""
        return self.blue.score, self.yellow.score


def _team_state(info: pb.Referee.TeamInfo) -> TeamState:
    return TeamState(info.name, info.score, info.red_cards, info.yellow_cards,
                     tuple(t / 1e6 for t in info.yellow_card_times),
                     info.max_allowed_bots if info.HasField("max_allowed_bots") else None)


def state_from_packet(packet: pb.Referee, command_ms: int, received_ms: int,
                      turned: bool = False, source: str = "") -> GameState:
    """An accepted message as a :class:`GameState`; ``turned``: our world frame is SSL's
    turned by π (blue defends the positive half), as ``VisionReceiver``'s."""
    position = None
    if packet.HasField("designated_position"):
        sign = -1.0 if turned else 1.0
        position = (sign * packet.designated_position.x / 1000.0,
                    sign * packet.designated_position.y / 1000.0)
    next_command = None
    if packet.HasField("next_command"):
        next_command = COMMANDS[packet.next_command]
    return GameState(
        STAGES[packet.stage], COMMANDS[packet.command], packet.command_counter, command_ms,
        received_ms, _team_state(packet.blue), _team_state(packet.yellow),
        packet.stage_time_left / 1e6 if packet.HasField("stage_time_left") else None,
        next_command, position,
        packet.blue_team_on_positive_half if packet.HasField("blue_team_on_positive_half")
        else None, source)


# --- ours -> the wire ----------------------------------------------------------------------
def referee_packet(*, stage: str, command: str, command_counter: int, sent_us: int,
                   command_us: int, score: tuple[int, int] = (0, 0),
                   stage_time_left_s: float | None = None,
                   designated_position: tuple[float, float] | None = None,
                   next_command: str | None = None, source: str = "",
                   names: tuple[str, str] = ("blue", "yellow"),
                   red_cards: tuple[int, int] = (0, 0),
                   yellow_card_left_s: tuple[tuple[float, ...], tuple[float, ...]] = ((), ()),
                   ) -> pb.Referee:
    """A Referee message (times in us, UNIX; positions m in SSL's frame). Pairs are
    (blue, yellow)."""
    packet = pb.Referee(packet_timestamp=sent_us, stage=STAGES.index(stage),
                        command=COMMANDS.index(command),
                        command_counter=command_counter % COUNTER_MODULUS,
                        command_timestamp=command_us)
    if source:
        packet.source_identifier = source
    if stage_time_left_s is not None:
        packet.stage_time_left = round(stage_time_left_s * 1e6)
    if designated_position is not None:
        packet.designated_position.x = designated_position[0] * 1000.0
        packet.designated_position.y = designated_position[1] * 1000.0
    if next_command is not None:
        packet.next_command = COMMANDS.index(next_command)
    for k, info in enumerate((packet.blue, packet.yellow)):
        info.name, info.score, info.red_cards = names[k], score[k], red_cards[k]
        info.yellow_card_times.extend(round(t * 1e6) for t in yellow_card_left_s[k])
        info.yellow_cards = len(yellow_card_left_s[k])
        info.timeouts, info.timeout_time, info.goalkeeper = 4, 300_000_000, 0
    return packet


# --- the socket ----------------------------------------------------------------------------
@dataclass
class GameControllerCounters:
    datagrams: int = 0
    accepted: int = 0
    bad: int = 0  # datagrams dropped, for any reason
    dropped: dict[str, int] = field(default_factory=dict)  # by reason (DROP_REASONS)
    receive_errors: int = 0  # the socket failed to hand over a datagram (an OSError)
    commands: dict[str, int] = field(default_factory=dict)  # new commands taken, by name
    source_changes: int = 0  # sources followed after the first (a silent one given up)

    def drop(self, reason: str) -> None:
        self.bad += 1
        self.dropped[reason] = self.dropped.get(reason, 0) + 1


def counter_behind(counter: int, newest: int) -> bool:
    """Whether ``counter`` comes before ``newest`` (mod 2^32: the nearer way round)."""
    return 0 < (newest - counter) % COUNTER_MODULUS < COUNTER_MODULUS // 2


class GameControllerReceiver:
    """Listens to the game controller; :meth:`poll` takes in what came, never waiting.

    Args:
        address: the group (or unicast address) and port, and the interface.
        now_ms: the team server's clock (each command's arrival is stamped on it).
        turned: our world frame is SSL's turned by π (as ``VisionReceiver``'s).
        field: the field a designated position must lie on (default: SSL 2013).
    ``state`` is the newest accepted :class:`GameState` (None until one came); datagrams
    refused are counted in ``counters.dropped`` by reason.
    """

    def __init__(self, address: GameControllerAddress, now_ms: Callable[[], int],
                 turned: bool = False, field: FieldLayout | None = None) -> None:
        self.address = address
        self.now_ms = now_ms
        self.turned = turned
        self.field = field if field is not None else FieldLayout()
        self.state: GameState | None = None
        self.counters = GameControllerCounters()
        self._source: str | None = None
        self.sock = open_listener(address)

    def fileno(self) -> int:
        return self.sock.fileno()

    def poll(self) -> list[GameState]:
        """Every datagram waiting; returns the states accepted (oldest first)."""
        accepted = []
        while True:
            try:
                data, sender = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.counters.receive_errors += 1
                break
            self.counters.datagrams += 1
            try:
                state = self.take(data, f"{sender[0]}", self.now_ms())
            except GameControllerPacketError as exc:
                self.counters.drop(exc.reason)
                continue
            accepted.append(state)
        return accepted

    def take(self, data: bytes, sender: str, now_ms: int) -> GameState:
        """One datagram from ``sender`` (its IP) at ``now_ms``: the new state, or raises
        :class:`GameControllerPacketError` (the state is then unchanged)."""
        packet = decode(data)
        check_packet(packet, self.field)
        source = packet.source_identifier or sender
        last = self.state
        if last is not None and now_ms - last.received_ms >= SOURCE_TIMEOUT_S * 1000:
            if self._source is not None:
                self.counters.source_changes += 1
            last, self._source = None, None  # silent too long: whoever speaks now is followed
        if self._source is not None and source != self._source:
            raise GameControllerPacketError(f"Referee from {source!r}, not {self._source!r}",
                                            "other_source")
        command = COMMANDS[packet.command]
        new = last is None or packet.command_counter != last.command_counter
        if last is not None:
            if counter_behind(packet.command_counter, last.command_counter):
                raise GameControllerPacketError(
                    f"Referee command_counter {packet.command_counter} is behind "
                    f"{last.command_counter}", "stale_counter")
            if not new and command != last.command:
                raise GameControllerPacketError(
                    f"Referee command_counter {packet.command_counter} with {command}, "
                    f"which was {last.command}", "stale_counter")
        self._source = source
        state = state_from_packet(packet, now_ms if new else last.command_ms, now_ms,
                                  self.turned, source)
        self.state = state
        self.counters.accepted += 1
        if new:
            self.counters.commands[command] = self.counters.commands.get(command, 0) + 1
        return state

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> GameControllerReceiver:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class GameControllerPublisher:
    """Sends Referee messages as the game controller does (a simulated field's)."""

    def __init__(self, address: GameControllerAddress) -> None:
        self.address = address
        self.datagrams = 0
        self.send_errors = 0
        self.sock = open_sender(address)

    def send(self, packet: pb.Referee) -> None:
        self.send_bytes(packet.SerializeToString())

    def send_bytes(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, (self.address.host, self.address.port))
            self.datagrams += 1
        except OSError:  # a full buffer or no route: lost, as UDP loses datagrams
            self.send_errors += 1

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> GameControllerPublisher:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

