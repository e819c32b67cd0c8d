"""Command and status packets of the Bluetooth link (Tables 1 and 2, encoded as
docs/design.md, "Packets", fixes them).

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
from typing import Any, Final

from mypy_extensions import i64

from controllers.kinematics import wrap_angle
from controllers.packet_types import (  # noqa: F401 - re-exported: the codec's values
    COMMAND_LENGTH,
    COMMAND_START,
    KICK_NONE,
    KICK_NOW,
    KICK_ON_BALL,
    MAX_AGE_MS,
    MAX_DEG,
    MAX_MM,
    STATUS_LENGTH,
    STATUS_START,
    TERMINATOR,
    VALID_BALL,
    VALID_TARGET,
    VALID_VISION,
    CommandPacket,
    PacketError,
    StatusPacket,
)

# What the codec's public functions take, annotated as what they check rather than what
# they expect: a wrong type is a PacketError naming the field, compiled or not (mypyc
# would turn a narrower annotation into a bare TypeError at the call).
Value = Any  # a number (m, rad, s) or a digit, as the parameter's name says
Data = Any  # bytes or bytearray


# Field tables (name, width, signed): the one description the codec and its errors use.
# Not Final: mypyc would build a Final tuple afresh at every use (here twelve tuples a
# decoded packet), where a module global is one dict lookup.
_COMMAND_FIELDS: tuple[tuple[str, int, bool], ...] = (
    ("target_x", 5, True), ("target_y", 5, True), ("target_theta", 4, True),
    ("vision_x", 5, True), ("vision_y", 5, True), ("vision_theta", 4, True),
    ("vision_age", 3, False), ("kick_force", 1, False), ("kick_command", 1, False),
    ("dribbler", 1, False), ("validity", 1, False),
)
_STATUS_FIELDS: tuple[tuple[str, int, bool], ...] = (
    ("target_x", 5, True), ("target_y", 5, True), ("target_theta", 4, True),
    ("x", 5, True), ("y", 5, True), ("theta", 4, True),
    ("kick_force", 1, False), ("kick_and_possession", 1, False), ("dribbler", 1, False),
)

_SIGNED: Final = 0x80  # a layout byte's flag: the field has a sign


def _layout(table: tuple[tuple[str, int, bool], ...]) -> bytes:
    """A table as _read_fields walks it: a byte per field, its width, plus _SIGNED if signed
    (indexing bytes is native once compiled, where each row of the table is a tuple to
    unpack and unbox)."""
    return bytes(width | (_SIGNED if signed else 0) for _, width, signed in table)


_COMMAND_LAYOUT: Final = _layout(_COMMAND_FIELDS)
_STATUS_LAYOUT: Final = _layout(_STATUS_FIELDS)

# Final: mypyc folds them into the code (a plain module global is a dict lookup per use).
_PLUS: Final = 43  # ord("+")
_MINUS: Final = 45  # ord("-")
_ZERO: Final = 48  # ord("0")
_NINE: Final = 57  # ord("9")
# math.degrees and math.radians are these very products (CPython's mathmodule.c), written
# out so that compiled code multiplies unboxed floats instead of calling the math module.
_DEGREES_PER_RADIAN: Final = 180.0 / math.pi
_RADIANS_PER_DEGREE: Final = math.pi / 180.0


def _read_fields(data: bytes | bytearray, start: int, length: int,
                 layout: bytes) -> list[int] | None:
    """The fields' integers, in table order (``layout``: :func:`_layout` of the table), or
    None unless ``data`` is exactly the start byte, each field (a sign, then digits, where
    signed; ASCII digits only) and the terminator. A loop over the bytes, not a regular
    expression and ``int`` per field: the link decodes over a hundred packets a second per
    robot."""
    raw = data if isinstance(data, bytes) else bytes(data)  # one type: compiled, bytes index fast
    if len(raw) != length or raw[0] != start or raw[length - 1] != TERMINATOR:
        return None
    fields = []
    i: i64 = 1  # i64: native machine integers once compiled (no tag checks), int otherwise
    for k in range(len(layout)):
        code: i64 = layout[k]
        end: i64 = i + (code & ~_SIGNED)
        negative = False
        if code & _SIGNED:
            sign: i64 = raw[i]
            if sign == _MINUS:
                negative = True
            elif sign != _PLUS:
                return None
            i += 1
        value: i64 = 0
        while i < end:
            digit: i64 = raw[i]
            if digit < _ZERO or digit > _NINE:
                return None
            value = value * 10 + (digit - _ZERO)
            i += 1
        fields.append(-value if negative else value)
    return fields


def _byte_spans(table: tuple[tuple[str, int, bool], ...]) -> dict[str, str]:
    """Each field's bytes as error messages name them: "byte 33", "bytes 11-14"."""
    spans = {}
    i = 1
    for name, width, _ in table:
        spans[name] = f"byte {i}" if width == 1 else f"bytes {i}-{i + width - 1}"
        i += width
    return spans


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


def decode_command(data: Data) -> CommandPacket:
    """37 bytes -> CommandPacket in SI units; raises PacketError."""
    if not (isinstance(data, bytes) or isinstance(data, bytearray)):
        raise PacketError(f"command packet: expected bytes, got {type(data).__name__}", "type")
    fields = _read_fields(data, COMMAND_START, COMMAND_LENGTH, _COMMAND_LAYOUT)
    if fields is None:
        raise _explain(bytes(data), "command", COMMAND_START, COMMAND_LENGTH, _COMMAND_FIELDS)
    tx, ty, tth, vx, vy, vth, age, force, kick, dribbler, validity = fields
    if not (-MAX_DEG <= tth <= MAX_DEG and -MAX_DEG <= vth <= MAX_DEG):
        for name, degrees in (("target_theta", tth), ("vision_theta", vth)):
            if not -MAX_DEG <= degrees <= MAX_DEG:
                raise _out_of_range("command", _COMMAND_BYTES, name, degrees, "-180 to +180 deg")
    if kick > KICK_ON_BALL:
        raise _out_of_range("command", _COMMAND_BYTES, "kick_command", kick, "0-2")
    if validity > 7:
        raise _out_of_range("command", _COMMAND_BYTES, "validity", validity, "0-7")
    return CommandPacket(tx / 1000.0, ty / 1000.0, tth * _RADIANS_PER_DEGREE,
                         vx / 1000.0, vy / 1000.0, vth * _RADIANS_PER_DEGREE, age / 1000.0,
                         force, kick, dribbler, validity)


def decode_status(data: Data) -> StatusPacket:
    """33 bytes -> StatusPacket in SI units; raises PacketError."""
    if not (isinstance(data, bytes) or isinstance(data, bytearray)):
        raise PacketError(f"status packet: expected bytes, got {type(data).__name__}", "type")
    fields = _read_fields(data, STATUS_START, STATUS_LENGTH, _STATUS_LAYOUT)
    if fields is None:
        raise _explain(bytes(data), "status", STATUS_START, STATUS_LENGTH, _STATUS_FIELDS)
    tx, ty, tth, x, y, th, force, kick_and_possession, dribbler = fields
    if not (-MAX_DEG <= tth <= MAX_DEG and -MAX_DEG <= th <= MAX_DEG):
        for name, degrees in (("target_theta", tth), ("theta", th)):
            if not -MAX_DEG <= degrees <= MAX_DEG:
                raise _out_of_range("status", _STATUS_BYTES, name, degrees, "-180 to +180 deg")
    possession, kick = divmod(kick_and_possession, 4)
    if kick > KICK_ON_BALL or possession > 1:
        raise _out_of_range("status", _STATUS_BYTES, "kick_and_possession",
                            kick_and_possession, "kick command 0-2 + 4 * possession")
    return StatusPacket(tx / 1000.0, ty / 1000.0, tth * _RADIANS_PER_DEGREE,
                        x / 1000.0, y / 1000.0, th * _RADIANS_PER_DEGREE,
                        force, kick, bool(possession), dribbler)


def _is_number(value: Value) -> bool:
    """What encode accepts for a position, angle or age: an int or a float (bool is an int)."""
    return isinstance(value, float) or isinstance(value, int)


def _half_away(value: float) -> int:
    """``value`` rounded to an integer, halves away from zero (the packets' rounding);
    ValueError for nan, OverflowError for an infinity."""
    return int(value + 0.5) if value >= 0.0 else -int(0.5 - value)


def _finite(value: Value) -> bool:
    """An int or float that is a finite float (an int beyond float's range is not)."""
    if not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _pose_units(x: Value, y: Value, theta: Value) -> tuple[int, int, int]:
    """A pose (m, m, rad; ints or floats) in a packet's units: mm, mm, whole degrees in
    [-180, 180], rounded half away from zero; the fast paths' arithmetic. On unboxed floats
    once compiled (an int converts as Python's int * float does; one beyond float's range
    is a TypeError there, an OverflowError in plain Python); ValueError for nan."""
    fx: float = x
    fy: float = y
    fth: float = theta
    return (_half_away(fx * 1000.0), _half_away(fy * 1000.0),
            _half_away(wrap_angle(fth) * _DEGREES_PER_RADIAN))


def _mm(kind: str, name: str, metres: Value) -> int:
    if not _finite(metres):
        raise PacketError(f"{kind} packet: {name} = {metres!r} is not a finite number", "type")
    scaled = metres * 1000.0
    # Out of range before rounding: a huge metres value would overflow to inf here.
    if -MAX_MM - 1 < scaled < MAX_MM + 1:
        mm = _half_away(scaled)
    else:
        mm = MAX_MM + 1  # beyond reach: fails the check below
    if not -MAX_MM <= mm <= MAX_MM:
        raise PacketError(f"{kind} packet: {name} = {metres!r} m is outside +-9.999 m", "range")
    return mm


def _deg(kind: str, name: str, radians: Value) -> int:
    if not _finite(radians):
        raise PacketError(f"{kind} packet: {name} = {radians!r} is not a finite number", "type")
    return _half_away(wrap_angle(radians) * _DEGREES_PER_RADIAN)  # [-180, 180]: the same heading


def _digit(kind: str, name: str, value: Value, top: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= top:
        raise PacketError(f"{kind} packet: {name} = {value!r} is not an integer 0-{top}",
                          "range")
    return value


# Each field's bytes for every value it can take, formatted once: the fast paths join
# them instead of formatting eleven numbers per packet (the same bytes: a test sweeps
# every value against the checked path).
_MM_FIELD: tuple[bytes, ...] = tuple(b"%+05d" % v for v in range(-MAX_MM, MAX_MM + 1))
_DEG_FIELD: tuple[bytes, ...] = tuple(b"%+04d" % v for v in range(-MAX_DEG, MAX_DEG + 1))
_AGE_FIELD: tuple[bytes, ...] = tuple(b"%03d" % v for v in range(MAX_AGE_MS + 1))
_DIGIT_FIELD: tuple[bytes, ...] = tuple(b"%d" % v for v in range(10))


def encode_command(cmd: CommandPacket) -> bytes:
    """CommandPacket -> its 37 bytes; raises PacketError for a value it cannot send."""
    c: Any = cmd  # its fields as they are, to be checked (a dataclass does not check them)
    return encode_command_fields(c.target_x, c.target_y, c.target_theta, c.vision_x,
                                 c.vision_y, c.vision_theta, c.vision_age, c.kick_force,
                                 c.kick_command, c.dribbler, c.validity)


def encode_command_fields(target_x: Value, target_y: Value, target_theta: Value,
                          vision_x: Value, vision_y: Value, vision_theta: Value,
                          vision_age: Value, kick_force: Value, kick_command: Value,
                          dribbler: Value, validity: Value) -> bytes:
    """encode_command without building a CommandPacket first (a team server sends 60 a
    second per robot)."""
    # Fast path, as in encode_status_fields: the numbers the checked path accepts, its own
    # arithmetic, one range check. Anything else falls through to the checked path, which
    # gives the same bytes or names what is wrong.
    if (_is_number(target_x) and _is_number(target_y) and _is_number(target_theta)
            and _is_number(vision_x) and _is_number(vision_y) and _is_number(vision_theta)
            and _is_number(vision_age)
            and type(kick_force) is int and type(kick_command) is int
            and type(dribbler) is int and type(validity) is int):
        try:
            tx, ty, tth = _pose_units(target_x, target_y, target_theta)
            vx, vy, vth = _pose_units(vision_x, vision_y, vision_theta)
            fage: float = vision_age  # unboxed, as in _pose_units
            age = fage * 1000.0
        except (TypeError, ValueError, OverflowError):  # nan, inf, an int beyond float
            pass
        else:
            if (-MAX_MM <= tx <= MAX_MM and -MAX_MM <= ty <= MAX_MM and -MAX_MM <= vx <= MAX_MM
                    and -MAX_MM <= vy <= MAX_MM and 0.0 <= age < MAX_AGE_MS + 0.5
                    and 0 <= kick_force <= 9 and 0 <= kick_command <= KICK_ON_BALL
                    and 0 <= dribbler <= 9 and 0 <= validity <= 7):
                mm, deg, digit = _MM_FIELD, _DEG_FIELD, _DIGIT_FIELD
                return b"".join((b"$", mm[tx + MAX_MM], mm[ty + MAX_MM], deg[tth + MAX_DEG],
                                 mm[vx + MAX_MM], mm[vy + MAX_MM], deg[vth + MAX_DEG],
                                 _AGE_FIELD[int(age + 0.5)], digit[kick_force],
                                 digit[kick_command], digit[dribbler], digit[validity], b"."))
    return _encode_command_checked(CommandPacket(
        target_x, target_y, target_theta, vision_x, vision_y, vision_theta, vision_age,
        kick_force, kick_command, dribbler, validity))


def _encode_command_checked(cmd: Any) -> bytes:  # a CommandPacket, fields unchecked
    age = cmd.vision_age
    if not _finite(age) or not 0.0 <= age * 1000.0 < MAX_AGE_MS + 0.5:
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


def encode_status(status: StatusPacket) -> bytes:
    """StatusPacket -> its 33 bytes; raises PacketError for a value it cannot send."""
    s: Any = status  # its fields as they are, to be checked
    return encode_status_fields(s.target_x, s.target_y, s.target_theta, s.x, s.y, s.theta,
                                s.kick_force, s.kick_command, s.possession, s.dribbler)


def encode_status_fields(target_x: Value, target_y: Value, target_theta: Value, x: Value,
                         y: Value, theta: Value, kick_force: Value, kick_command: Value,
                         possession: Value, dribbler: Value) -> bytes:
    """encode_status without building a StatusPacket first (the robot does this each period)."""
    # Fast path, as in encode_command_fields: the numbers the checked path accepts, its own
    # arithmetic on unboxed floats, one range check. Anything else falls through to the
    # checked path, which gives the same bytes or names what is wrong.
    if (_is_number(target_x) and _is_number(target_y) and _is_number(target_theta)
            and _is_number(x) and _is_number(y) and _is_number(theta)
            and type(kick_force) is int and type(kick_command) is int
            and type(dribbler) is int and type(possession) is bool):
        try:
            tx, ty, tth = _pose_units(target_x, target_y, target_theta)
            px, py, th = _pose_units(x, y, theta)
        except (TypeError, ValueError, OverflowError):  # nan, inf, an int beyond float
            pass
        else:
            if (-MAX_MM <= tx <= MAX_MM and -MAX_MM <= ty <= MAX_MM
                    and -MAX_MM <= px <= MAX_MM and -MAX_MM <= py <= MAX_MM
                    and 0 <= kick_force <= 9 and 0 <= kick_command <= KICK_ON_BALL
                    and 0 <= dribbler <= 9):
                mm, deg, digit = _MM_FIELD, _DEG_FIELD, _DIGIT_FIELD
                return b"".join((b"#", mm[tx + MAX_MM], mm[ty + MAX_MM], deg[tth + MAX_DEG],
                                 mm[px + MAX_MM], mm[py + MAX_MM], deg[th + MAX_DEG],
                                 digit[kick_force], digit[kick_command + 4 * possession],
                                 digit[dribbler], b"."))
    return _encode_status_checked(StatusPacket(target_x, target_y, target_theta, x, y, theta,
                                               kick_force, kick_command, possession, dribbler))


def _encode_status_checked(status: Any) -> bytes:  # a StatusPacket, fields unchecked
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
