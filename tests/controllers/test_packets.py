"""Command and status packets: exact bytes, round trips, and every field's errors."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.packets import (
    COMMAND_LENGTH,
    KICK_ON_BALL,
    STATUS_LENGTH,
    CommandPacket,
    PacketError,
    StatusPacket,
    _encode_command_checked,
    _encode_status_checked,
    decode_command,
    decode_status,
    encode_command,
    encode_status,
)

EXAMPLE = b"$+0450-0120+090-1500+2000-179123519" + b"7."
EXAMPLE_PACKET = CommandPacket(0.45, -0.12, math.radians(90), -1.5, 2.0, math.radians(-179),
                               0.123, 5, 1, 9, 7)

mm = st.integers(-9999, 9999).map(lambda v: v / 1000.0)
deg = st.integers(-180, 179).map(math.radians)  # +180 is sent as -180, the same heading
digit = st.integers(0, 9)
commands = st.builds(CommandPacket, mm, mm, deg, mm, mm, deg,
                     st.integers(0, 999).map(lambda v: v / 1000.0), digit,
                     st.integers(0, 2), digit, st.integers(0, 7))
statuses = st.builds(StatusPacket, mm, mm, deg, mm, mm, deg, digit, st.integers(0, 2),
                     st.booleans(), digit)


def test_the_design_s_example_bytes() -> None:
    assert len(EXAMPLE) == COMMAND_LENGTH
    assert decode_command(EXAMPLE) == EXAMPLE_PACKET
    assert encode_command(EXAMPLE_PACKET) == EXAMPLE
    assert EXAMPLE_PACKET.has_target and EXAMPLE_PACKET.has_vision
    assert EXAMPLE_PACKET.has_ball_handling


def test_status_bytes() -> None:
    status = StatusPacket(0.45, -0.12, math.pi / 2, 0.4404, -0.1216, -math.pi / 4, 5, 2, True,
                          9)
    data = encode_status(status)
    assert data == b"#+0450-0120+090+0440-0122-045569."
    assert len(data) == STATUS_LENGTH


@given(commands)
def test_command_round_trip(cmd: CommandPacket) -> None:
    assert decode_command(encode_command(cmd)) == cmd


@given(statuses)
def test_status_round_trip(status: StatusPacket) -> None:
    assert decode_status(encode_status(status)) == status


def test_rounding_is_half_away_from_zero_and_headings_wrap() -> None:
    cmd = CommandPacket(0.0005, -0.0005, math.radians(180.0), 0.00049, 0.0,
                        math.radians(-200.4), 0.0005)
    data = encode_command(cmd)
    assert data[1:15] == b"+0001-0001-180"
    assert data[15:32] == b"+0000+0000+160001"


def test_negative_zero_decodes() -> None:
    assert decode_command(b"$-0000+0000-000+0000+0000+000000000" + b"0.").target_x == 0.0


@pytest.mark.parametrize(("field", "value", "message"), [
    ("target_x", 10.0, "target_x = 10.0 m is outside"),
    ("target_y", -9.9996, "target_y"),
    ("vision_x", math.nan, "vision_x = nan is not a finite number"),
    ("vision_y", "1", "vision_y"),
    ("target_theta", math.inf, "target_theta"),
    ("vision_theta", None, "vision_theta"),
    ("vision_age", 1.0, "vision_age = 1.0 s is outside"),
    ("vision_age", -0.001, "vision_age"),
    ("kick_force", 10, "kick_force = 10 is not an integer 0-9"),
    ("kick_force", 2.0, "kick_force"),
    ("kick_command", 3, "kick_command = 3 is not an integer 0-2"),
    ("dribbler", -1, "dribbler"),
    ("validity", 8, "validity = 8 is not an integer 0-7"),
    ("validity", True, "validity"),
])
def test_encode_command_names_the_bad_field(field: str, value: object, message: str) -> None:
    fields = {"target_x": 0.0, field: value}
    with pytest.raises(PacketError, match=message):
        encode_command(CommandPacket(**fields))  # type: ignore[arg-type]


@pytest.mark.parametrize(("field", "value"), [
    ("target_x", 12.0), ("target_y", -10.0), ("target_theta", math.nan), ("x", 10.0),
    ("y", math.nan), ("theta", "north"), ("kick_force", 11),
    ("kick_command", KICK_ON_BALL + 1), ("possession", 1), ("dribbler", 10),
])
def test_encode_status_names_the_bad_field(field: str, value: object) -> None:
    fields = dict(target_x=0.0, target_y=0.0, target_theta=0.0, x=0.0, y=0.0, theta=0.0,
                  kick_force=0, kick_command=0, possession=False, dribbler=0)
    fields[field] = value
    with pytest.raises(PacketError, match=field):
        encode_status(StatusPacket(**fields))  # type: ignore[arg-type]


def _corrupt(data: bytes, index: int, byte: bytes) -> bytes:
    return data[:index] + byte + data[index + 1:]


@pytest.mark.parametrize(("index", "byte", "message", "reason"), [
    (0, b"#", "byte 0 is b'#', expected '\\$'", "framing"),
    (36, b",", "byte 36 is b',', expected '.'", "framing"),
    (1, b"0", r"byte 1 \(target_x\) is b'0', expected '\+' or '-'", "syntax"),
    (7, b"a", r"byte 7 \(target_y\) is b'a', expected a digit", "syntax"),
    (11, b" ", r"byte 11 \(target_theta\)", "syntax"),
    (15, b"*", r"byte 15 \(vision_x\)", "syntax"),
    (24, b"x", r"byte 24 \(vision_y\)", "syntax"),
    (28, b"+", r"byte 28 \(vision_theta\)", "syntax"),
    (30, b"-", r"byte 30 \(vision_age\)", "syntax"),
    (32, b"f", r"byte 32 \(kick_force\)", "syntax"),
    (33, b"3", r"byte 33 \(kick_command\) is 3, expected 0-2", "range"),
    (34, b"_", r"byte 34 \(dribbler\)", "syntax"),
    (35, b"8", r"byte 35 \(validity\) is 8, expected 0-7", "range"),
    (12, b"9", r"bytes 11-14 \(target_theta\) is 990, expected -180 to \+180", "range"),
    (27, b"8", r"bytes 25-28 \(vision_theta\) is -189", "range"),
])
def test_decode_command_says_which_byte_is_wrong(index: int, byte: bytes, message: str,
                                                 reason: str) -> None:
    with pytest.raises(PacketError, match=message) as error:
        decode_command(_corrupt(EXAMPLE, index, byte))
    assert error.value.reason == reason


@pytest.mark.parametrize("data", [EXAMPLE[:-1], EXAMPLE + b".", b"", EXAMPLE[:33]])
def test_decode_command_checks_the_length(data: bytes) -> None:
    with pytest.raises(PacketError, match=f"{len(data)} bytes, expected 37") as error:
        decode_command(data)
    assert error.value.reason == "length"


@pytest.mark.parametrize(("digit", "ok"), [(b"0", True), (b"2", True), (b"3", False),
                                           (b"4", True), (b"6", True), (b"7", False),
                                           (b"8", False)])
def test_status_kick_and_possession_digit(digit: bytes, ok: bool) -> None:
    data = b"#+0000+0000+000+0000+0000+0003" + digit + b"1."
    if ok:
        status = decode_status(data)
        assert status.kick_command + 4 * status.possession == int(digit)
    else:
        with pytest.raises(PacketError, match=r"byte 30 \(kick_and_possession\)"):
            decode_status(data)


@given(st.binary(max_size=60))
def test_arbitrary_bytes_raise_only_packet_error(data: bytes) -> None:
    for decode in (decode_command, decode_status):
        try:
            decode(data)
        except PacketError:
            pass


@given(commands, st.integers(0, COMMAND_LENGTH - 1), st.integers(0, 255))
def test_a_corrupted_command_never_decodes_to_something_else_silently(
        cmd: CommandPacket, index: int, value: int) -> None:
    data = encode_command(cmd)
    corrupted = _corrupt(data, index, bytes([value]))
    try:
        decoded = decode_command(corrupted)
    except PacketError:
        return
    # The only corruptions that decode are digit-for-digit or sign-for-sign swaps.
    assert (chr(data[index]) in "+-") == (chr(value) in "+-")
    assert chr(data[index]).isdigit() == chr(value).isdigit()
    assert isinstance(decoded, CommandPacket)


def test_decode_rejects_non_bytes() -> None:
    with pytest.raises(PacketError, match="expected bytes"):
        decode_command("$+0450")  # type: ignore[arg-type]


_ANY_NUMBER = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-12.0, 12.0),
    st.integers(-20, 20), st.booleans(), st.floats(-1.0, 1.0).map(np.float64),
    st.sampled_from([0.0005, -0.0005, 9.9995, -9.9995, 0.9995, 0.0004999, "1", None,
                     10**400, -10**400]))
_ANY_DIGIT = st.one_of(st.integers(-1, 10), st.booleans(), st.sampled_from([2.0, np.int64(3)]))


@settings(max_examples=500)
@given(st.builds(CommandPacket, _ANY_NUMBER, _ANY_NUMBER, _ANY_NUMBER, _ANY_NUMBER,
                 _ANY_NUMBER, _ANY_NUMBER, st.one_of(_ANY_NUMBER, st.floats(0.0, 0.9994)),
                 _ANY_DIGIT, _ANY_DIGIT, _ANY_DIGIT, _ANY_DIGIT))
def test_encode_commands_fast_path_gives_the_checked_paths_bytes_or_error(
        cmd: CommandPacket) -> None:
    assert _outcome(encode_command, cmd) == _outcome(_encode_command_checked, cmd)


def _outcome(encode, packet):
    """The bytes, or the PacketError's message and reason."""
    try:
        return encode(packet)
    except PacketError as error:
        return (str(error), error.reason)


@settings(max_examples=500)
@given(st.builds(StatusPacket, _ANY_NUMBER, _ANY_NUMBER, _ANY_NUMBER, _ANY_NUMBER,
                 _ANY_NUMBER, _ANY_NUMBER, _ANY_DIGIT, _ANY_DIGIT,
                 st.one_of(st.booleans(), st.sampled_from([0, 1, None])), _ANY_DIGIT))
def test_encode_statuses_fast_path_gives_the_checked_paths_bytes_or_error(
        status: StatusPacket) -> None:
    assert _outcome(encode_status, status) == _outcome(_encode_status_checked, status)


def test_a_heading_far_out_encodes_in_range_on_both_paths() -> None:
    # hypothesis found it: wrap_angle gave -4.0 rad, the checked path wrote -229 degrees
    # and the fast path read its table at a negative index (+132)
    status = StatusPacket(0.0, 0.0, 0.0, 0.0, 0.0, 8085362553375199.0, 0, 0, False, 0)
    data = encode_status(status)
    assert data == _encode_status_checked(status)
    assert -180 <= int(data[25:29]) <= 180


def test_the_fast_paths_field_tables_give_the_checked_paths_bytes_for_every_value() -> None:
    """The fast paths join preformatted fields: every millimetre, degree, age and digit
    they can send gives the checked path's bytes."""
    for mm in range(-9999, 10000):
        m = mm / 1000.0
        status = StatusPacket(m, -m, 0.0, m, -m, 0.0, mm % 10, mm % 3, mm % 2 == 0, 9 - mm % 10)
        assert encode_status(status) == _encode_status_checked(status)
    for degrees in range(-180, 181):
        a = math.radians(degrees)
        cmd = CommandPacket(0.0, 0.0, a, 0.0, 0.0, -a, (degrees + 180) / 1000.0,
                            degrees % 10, degrees % 3, degrees % 10, degrees % 8)
        assert encode_command(cmd) == _encode_command_checked(cmd)
    for ms in range(1000):
        cmd = CommandPacket(vision_age=ms / 1000.0, validity=7)
        assert encode_command(cmd) == _encode_command_checked(cmd)


@pytest.mark.parametrize("field", range(7))
def test_an_integer_beyond_floats_range_is_a_packet_error_naming_it(field: int) -> None:
    values: list = [0.0] * 7
    values[field] = 10**400
    with pytest.raises(PacketError, match="is (not a finite number|outside 0-0.999 s)"):
        encode_command(CommandPacket(*values, 0, 0, 0, 7))
    if field < 6:
        with pytest.raises(PacketError, match="is not a finite number"):
            encode_status(StatusPacket(*values[:6], 0, 0, False, 0))
