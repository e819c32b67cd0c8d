"""Online-tuning frames (Sec. 3.3: "tune the gains ... using serial commands and getting the
results of the step commands"); their format is ours, documented in docs/protocol.md.

A frame is ASCII: ``!`` · op letter · ``,field`` per field · ``*`` · CRC-8 of the bytes
between ``!`` and ``*`` as two upper-case hex digits · ``\\n``. ``!`` and ``*`` never occur
inside command (``$``) or status (``#``) packets, nor ``$``/``#`` here, so the three kinds
share the link without confusion. Requests go team server -> robot, replies robot -> team
server; all values are SI (m, rad, s) except times on the wire, in whole ms.
"""

import math
import re
from collections.abc import Callable
from dataclasses import dataclass

from controllers.config import LOOP_NAMES
from controllers.packets import PacketError
from controllers.pid import PidGains

TUNING_START = ord("!")
MAX_TUNING_LENGTH = 200  # bytes, "!" to "\n"; the longest real frame (K, 7 gains) is < 190

DONE = "done"  # end reasons of a step test
ABORTED = "aborted"  # a command with a valid target took the robot back
BUSY = "busy"  # reject reasons
BAD_AMPLITUDE = "amplitude"
BAD_DURATION = "duration"

_GAIN_FIELDS = ("kp", "ki", "kd", "tf", "output_limit", "integrator_limit", "kff")


def _crc8_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_CRC8_TABLE = _crc8_table()


def crc8(data: bytes) -> int:
    """CRC-8/SMBUS: polynomial 0x07, initial 0, no reflection; crc8(b"123456789") == 0xF4.

    Unlike an NMEA-style XOR it catches swapped bytes and every error of up to two bits.
    """
    crc = 0
    table = _CRC8_TABLE
    for byte in data:
        crc = table[crc ^ byte]
    return crc


# --- requests: team server -> robot ----------------------------------------------------


@dataclass(frozen=True, slots=True)
class GetGains:
    """Ask for the gains of one loop (w1, w2, w3, x, y, th); answered by GainsReport."""

    loop: str


@dataclass(frozen=True, slots=True)
class SetGains:
    """Replace the gains of one loop at once; answered by GainsReport of the new gains."""

    loop: str
    gains: PidGains


@dataclass(frozen=True, slots=True)
class StartStepTest:
    """Step one loop's set point by amplitude (m/s for a wheel, m for x/y, rad for th)
    for duration seconds; answered by StepTestStarted, StepSample..., StepTestEnded."""

    loop: str
    amplitude: float
    duration: float  # s


# --- replies: robot -> team server -----------------------------------------------------


@dataclass(frozen=True, slots=True)
class GainsReport:
    loop: str
    gains: PidGains


@dataclass(frozen=True, slots=True)
class StepTestStarted:
    loop: str
    amplitude: float
    duration: float  # s
    sample_period: float  # s between samples


@dataclass(frozen=True, slots=True)
class StepSample:
    """One control period of a step test, in the tested loop's units."""

    seq: int  # 0, 1, 2, ... so the client sees lost frames
    t: float  # s since the step
    setpoint: float
    measurement: float
    output: float  # the controller's output (duty for a wheel loop, m/s or rad/s above)


@dataclass(frozen=True, slots=True)
class StepTestEnded:
    loop: str
    samples: int  # how many StepSample frames the test sent
    reason: str  # DONE or ABORTED


@dataclass(frozen=True, slots=True)
class Rejected:
    op: str  # the request's op letter
    reason: str  # BUSY, BAD_AMPLITUDE or BAD_DURATION


TuningRequest = GetGains | SetGains | StartStepTest
TuningReply = GainsReport | StepTestStarted | StepSample | StepTestEnded | Rejected
TuningFrame = TuningRequest | TuningReply


# --- field text ------------------------------------------------------------------------

_NUMBER = re.compile(r"-?\d+(\.\d+)?(e[+-]\d+)?")
_INTEGER = re.compile(r"\d{1,9}")
_MAX_COUNT = 999_999_999  # the most _INTEGER can carry
_OP = re.compile("[A-Z]")
_WORD = re.compile(r"[a-z_]{1,16}")
_FRAME = re.compile(rb"!([A-Z](?:,[0-9A-Za-z_.+-]*)*)\*([0-9A-F]{2})\n")


def _number_text(name: str, value: float, spec: str = "r") -> str:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise PacketError(f"tuning frame: {name} = {value!r} is not a finite number", "type")
    return repr(float(value)) if spec == "r" else format(value, spec)


def _count_text(name: str, value: int) -> str:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= _MAX_COUNT:
        raise PacketError(f"tuning frame: {name} = {value!r} is not an integer "
                          f"0-{_MAX_COUNT}", "range")
    return str(value)


def _ms_text(name: str, seconds: float) -> str:
    _number_text(name, seconds)
    ms = round(seconds * 1000.0)
    if not 0 <= ms <= _MAX_COUNT:
        raise PacketError(f"tuning frame: {name} = {seconds!r} s is outside 0-{_MAX_COUNT} ms",
                          "range")
    return str(ms)


def _text(name: str, value: str, pattern: re.Pattern[str]) -> str:
    if not isinstance(value, str) or pattern.fullmatch(value) is None:
        raise PacketError(f"tuning frame: {name} = {value!r} is malformed", "type")
    return value


def _loop_text(loop: str) -> str:
    if loop not in LOOP_NAMES:
        raise PacketError(f"tuning frame: unknown loop {loop!r}", "range")
    return loop


def _encode_fields(frame: TuningFrame) -> list[str]:
    match frame:
        case GetGains(loop):
            return ["G", _loop_text(loop)]
        case SetGains(loop, gains) | GainsReport(loop, gains):
            op = "S" if isinstance(frame, SetGains) else "K"
            return [op, _loop_text(loop),
                    *(_number_text(n, getattr(gains, n)) for n in _GAIN_FIELDS)]
        case StartStepTest(loop, amplitude, duration):
            return ["T", _loop_text(loop), _number_text("amplitude", amplitude),
                    _ms_text("duration", duration)]
        case StepTestStarted(loop, amplitude, duration, sample_period):
            return ["B", _loop_text(loop), _number_text("amplitude", amplitude),
                    _ms_text("duration", duration), _ms_text("sample_period", sample_period)]
        case StepSample(seq, t, setpoint, measurement, output):
            # Five significant digits: 0.1 mm, 0.1 mm/s, 1e-4 rad, 1e-5 duty in range.
            return ["P", _count_text("seq", seq), _ms_text("t", t),
                    _number_text("setpoint", setpoint, ".5g"),
                    _number_text("measurement", measurement, ".5g"),
                    _number_text("output", output, ".5g")]
        case StepTestEnded(loop, samples, reason):
            return ["E", _loop_text(loop), _count_text("samples", samples),
                    _text("reason", reason, _WORD)]
        case Rejected(op, reason):
            return ["N", _text("op", op, _OP), _text("reason", reason, _WORD)]
    raise PacketError(f"tuning frame: cannot encode {type(frame).__name__}", "type")


def encode_tuning(frame: TuningFrame) -> bytes:
    """A tuning frame -> its bytes, checksum and newline included; raises PacketError."""
    body = ",".join(_encode_fields(frame)).encode("ascii")
    data = b"!" + body + b"*%02X\n" % crc8(body)
    if len(data) > MAX_TUNING_LENGTH:
        raise PacketError(f"tuning frame: {len(data)} bytes, over {MAX_TUNING_LENGTH}", "length")
    return data


# --- decoding --------------------------------------------------------------------------


def _field(fields: list[str], i: int, pattern: re.Pattern[str], name: str) -> str:
    value = fields[i]
    if pattern.fullmatch(value) is None:
        raise PacketError(f"tuning frame: field {i} ({name}) is {value!r}", "syntax")
    return value


def _number(fields: list[str], i: int, name: str) -> float:
    value = float(_field(fields, i, _NUMBER, name))
    if not math.isfinite(value):
        raise PacketError(f"tuning frame: field {i} ({name}) overflows", "range")
    return value


def _seconds(fields: list[str], i: int, name: str) -> float:
    return int(_field(fields, i, _INTEGER, name)) / 1000.0


def _loop(fields: list[str], i: int) -> str:
    loop = fields[i]
    if loop not in LOOP_NAMES:
        raise PacketError(f"tuning frame: field {i} (loop) is {loop!r}, "
                          f"expected one of {LOOP_NAMES}", "range")
    return loop


def _gains(fields: list[str]) -> PidGains:
    values = [_number(fields, 2 + i, name) for i, name in enumerate(_GAIN_FIELDS)]
    try:
        return PidGains(*values)
    except ValueError as error:
        raise PacketError(f"tuning frame: {error}", "range") from None


_DECODERS: dict[str, tuple[int, Callable[[list[str]], TuningFrame]]] = {
    "G": (2, lambda f: GetGains(_loop(f, 1))),
    "S": (9, lambda f: SetGains(_loop(f, 1), _gains(f))),
    "T": (4, lambda f: StartStepTest(_loop(f, 1), _number(f, 2, "amplitude"),
                                     _seconds(f, 3, "duration"))),
    "K": (9, lambda f: GainsReport(_loop(f, 1), _gains(f))),
    "B": (5, lambda f: StepTestStarted(_loop(f, 1), _number(f, 2, "amplitude"),
                                       _seconds(f, 3, "duration"),
                                       _seconds(f, 4, "sample_period"))),
    "P": (6, lambda f: StepSample(int(_field(f, 1, _INTEGER, "seq")), _seconds(f, 2, "t"),
                                  _number(f, 3, "setpoint"), _number(f, 4, "measurement"),
                                  _number(f, 5, "output"))),
    "E": (4, lambda f: StepTestEnded(_loop(f, 1), int(_field(f, 2, _INTEGER, "samples")),
                                     _field(f, 3, _WORD, "reason"))),
    "N": (3, lambda f: Rejected(_field(f, 1, _OP, "op"),
                                _field(f, 2, _WORD, "reason"))),
}
REQUEST_OPS = frozenset("GST")
REPLY_OPS = frozenset("KBPEN")


def decode_tuning(data: bytes, ops: frozenset[str] = REQUEST_OPS | REPLY_OPS) -> TuningFrame:
    """Bytes of one frame -> the frame; raises PacketError. ``ops`` limits the accepted
    op letters (the robot takes only requests, the team server only replies)."""
    if not isinstance(data, bytes | bytearray):
        raise PacketError(f"tuning frame: expected bytes, got {type(data).__name__}", "type")
    if len(data) > MAX_TUNING_LENGTH:
        raise PacketError(f"tuning frame: {len(data)} bytes, over {MAX_TUNING_LENGTH}", "length")
    match = _FRAME.fullmatch(data)
    if match is None:
        raise PacketError(f"tuning frame: malformed {bytes(data[:24])!r}...", "framing")
    body, checksum = match.groups()
    if crc8(body) != int(checksum, 16):
        raise PacketError(f"tuning frame: checksum {checksum.decode()} does not match "
                          f"{crc8(body):02X}", "checksum")
    fields = body.decode("ascii").split(",")
    op = fields[0]
    if op not in _DECODERS:
        raise PacketError(f"tuning frame: unknown op {op!r}", "syntax")
    if op not in ops:
        raise PacketError(f"tuning frame: op {op!r} is not expected at this end", "unexpected")
    count, build = _DECODERS[op]
    if len(fields) != count:
        raise PacketError(f"tuning frame: op {op} takes {count - 1} fields, got "
                          f"{len(fields) - 1}", "syntax")
    return build(fields)
