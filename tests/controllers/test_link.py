"""The streaming frame parser: splits anywhere, resyncs, drops and counts, never raises."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.config import WHEEL_GAINS
from controllers.link import FrameParser
from controllers.packets import CommandPacket, StatusPacket, encode_command, encode_status
from controllers.tuning_frames import (
    MAX_TUNING_LENGTH,
    GainsReport,
    GetGains,
    SetGains,
    StartStepTest,
    StepSample,
    encode_tuning,
)

ROBOT_FRAMES = [
    CommandPacket(0.45, -0.12, math.radians(90), 0.44, -0.121, math.radians(89), 0.123, 5, 1,
                  9, 7),
    CommandPacket(-2.0, 1.5, 0.0, validity=1),
    GetGains("th"),
    SetGains("w2", WHEEL_GAINS),
    StartStepTest("x", 0.3, 1.5),
]
SERVER_FRAMES = [
    StatusPacket(0.5, 0.0, 0.0, 0.499, 0.002, math.radians(-1), 0, 2, True, 3),
    GainsReport("x", WHEEL_GAINS),
    StepSample(12, 0.24, 0.3, 0.2113, 0.634),
]


def _encode(frame: object) -> bytes:
    if isinstance(frame, CommandPacket):
        return encode_command(frame)
    if isinstance(frame, StatusPacket):
        return encode_status(frame)
    return encode_tuning(frame)  # type: ignore[arg-type]


def _feed_split(parser: FrameParser, data: bytes, cuts: list[int]) -> list[object]:
    frames: list[object] = []
    last = 0
    for cut in sorted(cuts) + [len(data)]:
        frames += parser.feed(data[last:cut])
        last = max(last, cut)
    return frames


def _counters(parser: FrameParser) -> tuple[dict[str, int], dict[str, int], int]:
    return (parser.ok, parser.dropped, parser.junk_bytes)


junk = st.binary(max_size=8).map(lambda b: b.translate(None, b"$#!"))


@settings(max_examples=60)
@given(st.lists(st.tuples(st.sampled_from(range(len(ROBOT_FRAMES))), junk), max_size=12),
       st.lists(st.integers(0, 600), max_size=20))
def test_a_stream_split_anywhere_parses_to_the_same_frames(
        picks: list[tuple[int, bytes]], cuts: list[int]) -> None:
    sent = [ROBOT_FRAMES[i] for i, _ in picks]
    data = b"".join(noise + _encode(ROBOT_FRAMES[i]) for i, noise in picks)
    whole = FrameParser.for_robot()
    assert whole.feed(data) == sent
    split = FrameParser.for_robot()
    assert _feed_split(split, data, cuts) == sent
    assert _counters(split) == _counters(whole)
    assert whole.dropped == {}
    assert whole.junk_bytes == sum(len(noise) for _, noise in picks)


@settings(max_examples=200)
@given(st.binary(max_size=400), st.lists(st.integers(0, 400), max_size=10))
def test_arbitrary_bytes_never_raise_and_splitting_changes_nothing(data: bytes,
                                                                   cuts: list[int]) -> None:
    for make in (FrameParser.for_robot, FrameParser.for_team_server):
        whole = make()
        frames = whole.feed(data)
        split = make()
        assert _feed_split(split, data, cuts) == frames
        assert _counters(split) == _counters(whole)
        assert len(whole._buffer) < MAX_TUNING_LENGTH


@settings(max_examples=100)
@given(st.lists(st.sampled_from(SERVER_FRAMES), max_size=8),
       st.lists(st.tuples(st.integers(0, 300), st.integers(0, 255)), max_size=4))
def test_corruption_costs_only_the_frames_it_touches(frames: list[object],
                                                     hits: list[tuple[int, int]]) -> None:
    chunks = [_encode(f) for f in frames]
    data = bytearray(b"".join(chunks))
    touched = set()
    for position, value in hits:
        if position < len(data):
            data[position] = value
            touched.add(position)
    parser = FrameParser.for_team_server()
    got = parser.feed(bytes(data))
    start = 0
    intact = []
    for frame, chunk in zip(frames, chunks, strict=True):
        if not any(start <= p < start + len(chunk) for p in touched):
            intact.append(frame)
        start += len(chunk)
    # Every untouched frame still arrives (a CRC/grammar-valid corruption may add one).
    it = iter(got)
    assert all(any(g == f for g in it) for f in intact)


def test_a_truncated_frame_does_not_swallow_the_next() -> None:
    good = encode_command(ROBOT_FRAMES[0])
    parser = FrameParser.for_robot()
    assert parser.feed(good[:20] + good + good[:5]) == [ROBOT_FRAMES[0]]
    assert parser.dropped == {"command/truncated": 1}
    assert parser.feed(encode_tuning(GetGains("x"))) == [GetGains("x")]
    assert parser.dropped == {"command/truncated": 2}


def test_bad_frames_are_counted_by_kind_and_reason() -> None:
    command = bytearray(encode_command(ROBOT_FRAMES[1]))
    command[33] = ord("7")  # kick command 7
    tuning = bytearray(encode_tuning(GetGains("w1")))
    tuning[3] = ord("2")  # w2: the checksum no longer matches
    reply = encode_tuning(GainsReport("x", WHEEL_GAINS))  # a reply sent to the robot
    parser = FrameParser.for_robot()
    data = (bytes(command) + bytes(tuning) + reply + b"!" + b"G" * MAX_TUNING_LENGTH
            + encode_status(SERVER_FRAMES[0]) + encode_command(ROBOT_FRAMES[1]))
    assert parser.feed(data) == [ROBOT_FRAMES[1]]
    assert parser.dropped == {"command/range": 1, "tuning/checksum": 1,
                              "tuning/unexpected": 1, "tuning/too_long": 1}
    assert parser.ok == {"command": 1, "tuning": 0}


def test_the_team_server_end_takes_status_and_replies() -> None:
    parser = FrameParser.for_team_server()
    data = b"".join(_encode(f) for f in SERVER_FRAMES) + encode_command(ROBOT_FRAMES[1])
    got = parser.feed(data)
    assert got[0] == SERVER_FRAMES[0] and got[1] == SERVER_FRAMES[1]
    assert got[2] == StepSample(12, 0.24, 0.3, 0.2113, 0.634)
    assert len(got) == 3
    assert parser.junk_bytes == 37  # a command packet means nothing here
