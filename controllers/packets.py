"""Command and status packets of the Bluetooth link (Tables 1 and 2, as the brief fixes them).

Command, 37 ASCII bytes::

    $ | target x(5) y(5) theta(4) | vision x(5) y(5) theta(4) | age(3)
      | kick force(1) kick command(1) dribbler(1) | validity(1) | .

Status, 33 ASCII bytes::

    # | last commanded x(5) y(5) theta(4) | fused x(5) y(5) theta(4)
      | kick force(1) kick command + 4*possession(1) dribbler(1) | .

Positions are signed, zero-padded mm (``+0450``), angles signed whole degrees (``-090``),
the age 000-999 ms. The dataclasses hold SI values (m, rad, s); conversion and rounding
(half away from zero) happen only in encode. Encode wraps angles to [-180, 180] degrees and
raises PacketError for any other value it cannot send; decode raises PacketError saying
which field and byte was wrong.
"""

import math
import re
from dataclasses import dataclass

from controllers.kinematics import wrap_angle

COMMAND_START = ord("$")
STATUS_START = ord("#")
TERMINATOR = ord(".")
COMMAND_LENGTH = 37
STATUS_LENGTH = 33

KICK_NONE = 0
KICK_NOW = 1
KICK_ON_BALL = 2  # fire as soon as the ball sensor sees the ball

VALID_TARGET = 1  # validity bits of a command
VALID_VISION = 2
VALID_BALL = 4

MAX_MM = 9999
MAX_DEG = 180
MAX_AGE_MS = 999

_BYTES = (bytes, bytearray)
_NUMBER = (int, float)  # what encode accepts for a position, angle or age (bool is an int)


class PacketError(ValueError):
    """A frame that cannot be encoded or decoded; ``reason`` is one of length, framing,
    syntax, range, checksum or type, for counting dropped frames."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


# Not frozen: a frozen dataclass's __init__ costs five times as much, and one of each is
# built every period. Treat them as values all the same.
@dataclass(slots=True)
class CommandPacket:
    """Team server -> robot. Only the parts flagged in ``validity`` carry data."""

    target_x: float = 0.0  # m, world frame
    target_y: float = 0.0  # m
    target_theta: float = 0.0  # rad
    vision_x: float = 0.0  # m, the vision system's view of this robot
    vision_y: float = 0.0  # m
    vision_theta: float = 0.0  # rad
    vision_age: float = 0.0  # s since the vision frame was captured
    kick_force: int = 0  # 0..9; 0 never kicks
    kick_command: int = KICK_NONE  # KICK_NONE, KICK_NOW or KICK_ON_BALL
    dribbler: int = 0  # 0..9, duty = digit / 9
    validity: int = 0  # VALID_TARGET | VALID_VISION | VALID_BALL

    @property
    def has_target(self) -> bool:
        return bool(self.validity & VALID_TARGET)

    @property
    def has_vision(self) -> bool:
        return bool(self.validity & VALID_VISION)

    @property
    def has_ball_handling(self) -> bool:
        return bool(self.validity & VALID_BALL)


@dataclass(slots=True)
class StatusPacket:
    """Robot -> team server, every 20 ms; every field always holds data."""

    target_x: float  # m, last commanded pose
    target_y: float
    target_theta: float  # rad
    x: float  # m, fused pose
    y: float
    theta: float  # rad
    kick_force: int  # last commanded, 0..9
    kick_command: int  # last commanded, 0..2
    possession: bool  # the ball sensor
    dribbler: int  # last commanded, 0..9


# Field tables (name, width, signed): the one description the codec and its errors use.
_COMMAND_FIELDS = (
    ("target_x", 5, True), ("target_y", 5, True), ("target_theta", 4, True),
    ("vision_x", 5, True), ("vision_y", 5, True), ("vision_theta", 4, True),
    ("vision_age", 3, False), ("kick_force", 1, False), ("kick_command", 1, False),
    ("dribbler", 1, False), ("validity", 1, False),
)
_STATUS_FIELDS = (
    ("target_x", 5, True), ("target_y", 5, True), ("target_theta", 4, True),
    ("x", 5, True), ("y", 5, True), ("theta", 4, True),
    ("kick_force", 1, False), ("kick_and_possession", 1, False), ("dribbler", 1, False),
)


def _pattern(start: str, table: tuple[tuple[str, int, bool], ...]) -> re.Pattern[bytes]:
    groups = "".join(rf"([+-]\d{{{w - 1}}})" if signed else rf"(\d{{{w}}})"
                     for _, w, signed in table)
    return re.compile(re.escape(start).encode() + groups.encode() + rb"\.")


def _byte_spans(table: tuple[tuple[str, int, bool], ...]) -> dict[str, str]:
    """Each field's bytes as error messages name them: "byte 33", "bytes 11-14"."""
    spans = {}
    i = 1
    for name, width, _ in table:
        spans[name] = f"byte {i}" if width == 1 else f"bytes {i}-{i + width - 1}"
        i += width
    return spans


_COMMAND_PATTERN = _pattern("$", _COMMAND_FIELDS)
_STATUS_PATTERN = _pattern("#", _STATUS_FIELDS)
_COMMAND_BYTES = _byte_spans(_COMMAND_FIELDS)
_STATUS_BYTES = _byte_spans(_STATUS_FIELDS)


def _explain(data: bytes, kind: str, start: int, length: int,
             table: tuple[tuple[str, int, bool], ...]) -> PacketError:
    """Say what made data fail its pattern (the slow path, for dropped frames only)."""
    if len(data) != length:
        return PacketError(f"{kind} packet: {len(data)} bytes, expected {length}", "length")
    if data[0] != start:
        return PacketError(f"{kind} packet: byte 0 is {data[0:1]!r}, expected {chr(start)!r}",
                           "framing")
    if data[-1] != TERMINATOR:
        return PacketError(f"{kind} packet: byte {length - 1} is {data[-1:]!r}, expected '.'",
                           "framing")
    i = 1
    for name, width, signed in table:
        for j in range(i, i + width):
            byte = data[j:j + 1]
            if j == i and signed:
                if byte not in (b"+", b"-"):
                    return PacketError(f"{kind} packet: byte {j} ({name}) is {byte!r}, "
                                       "expected '+' or '-'", "syntax")
            elif not byte.isdigit():
                return PacketError(f"{kind} packet: byte {j} ({name}) is {byte!r}, "
                                   "expected a digit", "syntax")
        i += width
    return PacketError(f"{kind} packet: malformed", "syntax")


def _out_of_range(kind: str, spans: dict[str, str], name: str, value: int,
                  allowed: str) -> PacketError:
    return PacketError(f"{kind} packet: {spans[name]} ({name}) is {value}, expected {allowed}",
                       "range")


def decode_command(data: bytes) -> CommandPacket:
    """37 bytes -> CommandPacket in SI units; raises PacketError."""
    if not isinstance(data, _BYTES):
        raise PacketError(f"command packet: expected bytes, got {type(data).__name__}", "type")
    match = _COMMAND_PATTERN.fullmatch(data)
    if match is None:
        raise _explain(bytes(data), "command", COMMAND_START, COMMAND_LENGTH, _COMMAND_FIELDS)
    tx, ty, tth, vx, vy, vth, age, force, kick, dribbler, validity = map(int, match.groups())
    if not (-MAX_DEG <= tth <= MAX_DEG and -MAX_DEG <= vth <= MAX_DEG):
        for name, degrees in (("target_theta", tth), ("vision_theta", vth)):
            if not -MAX_DEG <= degrees <= MAX_DEG:
                raise _out_of_range("command", _COMMAND_BYTES, name, degrees, "-180 to +180 deg")
    if kick > KICK_ON_BALL:
        raise _out_of_range("command", _COMMAND_BYTES, "kick_command", kick, "0-2")
    if validity > 7:
        raise _out_of_range("command", _COMMAND_BYTES, "validity", validity, "0-7")
    return CommandPacket(tx / 1000.0, ty / 1000.0, math.radians(tth),
                         vx / 1000.0, vy / 1000.0, math.radians(vth), age / 1000.0,
                         force, kick, dribbler, validity)


def decode_status(data: bytes) -> StatusPacket:
    """33 bytes -> StatusPacket in SI units; raises PacketError."""
    if not isinstance(data, _BYTES):
        raise PacketError(f"status packet: expected bytes, got {type(data).__name__}", "type")
    match = _STATUS_PATTERN.fullmatch(data)
    if match is None:
        raise _explain(bytes(data), "status", STATUS_START, STATUS_LENGTH, _STATUS_FIELDS)
    tx, ty, tth, x, y, th, force, kick_and_possession, dribbler = map(int, match.groups())
    if not (-MAX_DEG <= tth <= MAX_DEG and -MAX_DEG <= th <= MAX_DEG):
        for name, degrees in (("target_theta", tth), ("theta", th)):
            if not -MAX_DEG <= degrees <= MAX_DEG:
                raise _out_of_range("status", _STATUS_BYTES, name, degrees, "-180 to +180 deg")
    possession, kick = divmod(kick_and_possession, 4)
    if kick > KICK_ON_BALL or possession > 1:
        raise _out_of_range("status", _STATUS_BYTES, "kick_and_possession",
                            kick_and_possession, "kick command 0-2 + 4 * possession")
    return StatusPacket(tx / 1000.0, ty / 1000.0, math.radians(tth),
                        x / 1000.0, y / 1000.0, math.radians(th),
                        force, kick, bool(possession), dribbler)


def _mm(kind: str, name: str, metres: float) -> int:
    if not isinstance(metres, int | float) or not math.isfinite(metres):
        raise PacketError(f"{kind} packet: {name} = {metres!r} is not a finite number", "type")
    mm = metres * 1000.0
    # Out of range before rounding: a huge metres value would overflow to inf here.
    if -MAX_MM - 1 < mm < MAX_MM + 1:
        mm = int(mm + 0.5) if mm >= 0.0 else -int(0.5 - mm)
    if not -MAX_MM <= mm <= MAX_MM:
        raise PacketError(f"{kind} packet: {name} = {metres!r} m is outside +-9.999 m", "range")
    return mm


def _deg(kind: str, name: str, radians: float) -> int:
    if not isinstance(radians, int | float) or not math.isfinite(radians):
        raise PacketError(f"{kind} packet: {name} = {radians!r} is not a finite number", "type")
    degrees = math.degrees(wrap_angle(radians))  # [-180, 180): the same heading
    return int(degrees + 0.5) if degrees >= 0.0 else -int(0.5 - degrees)


def _digit(kind: str, name: str, value: int, top: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= top:
        raise PacketError(f"{kind} packet: {name} = {value!r} is not an integer 0-{top}",
                          "range")
    return value


_COMMAND_FORMAT = b"$%+05d%+05d%+04d%+05d%+05d%+04d%03d%d%d%d%d."


def encode_command(cmd: CommandPacket) -> bytes:
    """CommandPacket -> its 37 bytes; raises PacketError for a value it cannot send."""
    return encode_command_fields(cmd.target_x, cmd.target_y, cmd.target_theta, cmd.vision_x,
                                 cmd.vision_y, cmd.vision_theta, cmd.vision_age, cmd.kick_force,
                                 cmd.kick_command, cmd.dribbler, cmd.validity)


def encode_command_fields(target_x: float, target_y: float, target_theta: float,
                          vision_x: float, vision_y: float, vision_theta: float,
                          vision_age: float, kick_force: int, kick_command: int, dribbler: int,
                          validity: int) -> bytes:
    """encode_command without building a CommandPacket first (a team server sends 60 a
    second per robot)."""
    # Fast path, as in encode_status_fields: the numbers the checked path accepts, its own
    # arithmetic, one range check. Anything else falls through to the checked path, which
    # gives the same bytes or names what is wrong.
    tx, ty, tth, vx, vy, vth, age = (target_x, target_y, target_theta, vision_x, vision_y,
                                     vision_theta, vision_age)
    if (isinstance(tx, _NUMBER) and isinstance(ty, _NUMBER) and isinstance(tth, _NUMBER)
            and isinstance(vx, _NUMBER) and isinstance(vy, _NUMBER)
            and isinstance(vth, _NUMBER) and isinstance(age, _NUMBER)
            and type(kick_force) is int and type(kick_command) is int
            and type(dribbler) is int and type(validity) is int):
        try:
            tx *= 1000.0
            ty *= 1000.0
            vx *= 1000.0
            vy *= 1000.0
            age *= 1000.0
            tth = math.degrees(wrap_angle(tth))
            vth = math.degrees(wrap_angle(vth))
            tx = int(tx + 0.5) if tx >= 0.0 else -int(0.5 - tx)
            ty = int(ty + 0.5) if ty >= 0.0 else -int(0.5 - ty)
            vx = int(vx + 0.5) if vx >= 0.0 else -int(0.5 - vx)
            vy = int(vy + 0.5) if vy >= 0.0 else -int(0.5 - vy)
            tth = int(tth + 0.5) if tth >= 0.0 else -int(0.5 - tth)
            vth = int(vth + 0.5) if vth >= 0.0 else -int(0.5 - vth)
        except (ValueError, OverflowError):  # nan or inf
            pass
        else:
            if (-MAX_MM <= tx <= MAX_MM and -MAX_MM <= ty <= MAX_MM and -MAX_MM <= vx <= MAX_MM
                    and -MAX_MM <= vy <= MAX_MM and 0.0 <= age < MAX_AGE_MS + 0.5
                    and 0 <= kick_force <= 9 and 0 <= kick_command <= KICK_ON_BALL
                    and 0 <= dribbler <= 9 and 0 <= validity <= 7):
                return _COMMAND_FORMAT % (tx, ty, tth, vx, vy, vth, int(age + 0.5), kick_force,
                                          kick_command, dribbler, validity)
    return _encode_command_checked(CommandPacket(
        target_x, target_y, target_theta, vision_x, vision_y, vision_theta, vision_age,
        kick_force, kick_command, dribbler, validity))


def _encode_command_checked(cmd: CommandPacket) -> bytes:
    age = cmd.vision_age
    if not isinstance(age, int | float) or not 0.0 <= age * 1000.0 < MAX_AGE_MS + 0.5:
        raise PacketError(f"command packet: vision_age = {age!r} s is outside 0-0.999 s",
                          "range")
    k = "command"
    return (
        f"${_mm(k, 'target_x', cmd.target_x):+05d}{_mm(k, 'target_y', cmd.target_y):+05d}"
        f"{_deg(k, 'target_theta', cmd.target_theta):+04d}"
        f"{_mm(k, 'vision_x', cmd.vision_x):+05d}{_mm(k, 'vision_y', cmd.vision_y):+05d}"
        f"{_deg(k, 'vision_theta', cmd.vision_theta):+04d}{int(age * 1000.0 + 0.5):03d}"
        f"{_digit(k, 'kick_force', cmd.kick_force, 9)}"
        f"{_digit(k, 'kick_command', cmd.kick_command, KICK_ON_BALL)}"
        f"{_digit(k, 'dribbler', cmd.dribbler, 9)}{_digit(k, 'validity', cmd.validity, 7)}."
    ).encode("ascii")


_STATUS_FORMAT = b"#%+05d%+05d%+04d%+05d%+05d%+04d%d%d%d."  # bytes % beats f-string + encode


def encode_status(status: StatusPacket) -> bytes:
    """StatusPacket -> its 33 bytes; raises PacketError for a value it cannot send."""
    return encode_status_fields(status.target_x, status.target_y, status.target_theta,
                                status.x, status.y, status.theta, status.kick_force,
                                status.kick_command, status.possession, status.dribbler)


def encode_status_fields(target_x: float, target_y: float, target_theta: float, x: float,
                         y: float, theta: float, kick_force: int, kick_command: int,
                         possession: bool, dribbler: int) -> bytes:
    """encode_status without building a StatusPacket first (the robot does this each period)."""
    # Fast path: plain arithmetic, one range check. Anything odd falls through to the
    # checked path, which names what is wrong.
    try:
        tx = target_x * 1000.0
        ty = target_y * 1000.0
        px = x * 1000.0
        py = y * 1000.0
        tth = math.degrees(wrap_angle(target_theta))
        th = math.degrees(wrap_angle(theta))
        tx = int(tx + 0.5) if tx >= 0.0 else -int(0.5 - tx)
        ty = int(ty + 0.5) if ty >= 0.0 else -int(0.5 - ty)
        px = int(px + 0.5) if px >= 0.0 else -int(0.5 - px)
        py = int(py + 0.5) if py >= 0.0 else -int(0.5 - py)
        tth = int(tth + 0.5) if tth >= 0.0 else -int(0.5 - tth)
        th = int(th + 0.5) if th >= 0.0 else -int(0.5 - th)
        fast = (-MAX_MM <= tx <= MAX_MM and -MAX_MM <= ty <= MAX_MM
                and -MAX_MM <= px <= MAX_MM and -MAX_MM <= py <= MAX_MM
                and type(kick_force) is int and 0 <= kick_force <= 9
                and type(kick_command) is int and 0 <= kick_command <= KICK_ON_BALL
                and type(dribbler) is int and 0 <= dribbler <= 9
                and type(possession) is bool)
    except (TypeError, ValueError, OverflowError):
        fast = False
    if not fast:
        return _encode_status_checked(StatusPacket(target_x, target_y, target_theta, x, y,
                                                   theta, kick_force, kick_command,
                                                   possession, dribbler))
    return _STATUS_FORMAT % (tx, ty, tth, px, py, th, kick_force,
                             kick_command + 4 * possession, dribbler)


def _encode_status_checked(status: StatusPacket) -> bytes:
    k = "status"
    kick = _digit(k, "kick_command", status.kick_command, KICK_ON_BALL)
    if not isinstance(status.possession, bool):
        raise PacketError(f"status packet: possession = {status.possession!r} is not a bool",
                          "type")
    return (
        f"#{_mm(k, 'target_x', status.target_x):+05d}{_mm(k, 'target_y', status.target_y):+05d}"
        f"{_deg(k, 'target_theta', status.target_theta):+04d}"
        f"{_mm(k, 'x', status.x):+05d}{_mm(k, 'y', status.y):+05d}"
        f"{_deg(k, 'theta', status.theta):+04d}{_digit(k, 'kick_force', status.kick_force, 9)}"
        f"{kick + 4 * status.possession}{_digit(k, 'dribbler', status.dribbler, 9)}."
    ).encode("ascii")
