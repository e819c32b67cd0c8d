"""The game controller's Referee messages: codec, checks, the receiver's counters, over the
loopback as the game controller multicasts them."""

import math

import pytest

from fieldlink.game_controller import (
    COUNTER_MODULUS,
    DROP_REASONS,
    SOURCE_TIMEOUT_S,
    GameControllerAddress,
    GameControllerPacketError,
    GameControllerPublisher,
    GameControllerReceiver,
    counter_behind,
    decode,
    referee_packet,
)
from tests.fieldlink.field_helpers import free_udp_port, loopback_referee_address, wait_for


class FakeClock:
    def __init__(self) -> None:
        self.ms = 5_000

    def __call__(self) -> int:
        return self.ms


def _packet(command="STOP", counter=1, **kw) -> bytes:
    kw.setdefault("stage", "NORMAL_FIRST_HALF")
    return referee_packet(command=command, command_counter=counter, sent_us=1_700_000_000_000,
                          command_us=1_700_000_000_000, **kw).SerializeToString()


def _with_unknown(data: bytes, name: str, number: int, value: int) -> bytes:
    """``data`` with field ``name`` (number ``number``) holding ``value``, which its enum
    lacks (written by hand: our codec cannot make it)."""
    from fieldlink import ssl_gc_referee_message_pb2 as pb

    packet = pb.Referee()
    packet.ParseFromString(data)
    packet.ClearField(name)
    return packet.SerializePartialToString() + bytes([number << 3, value])


@pytest.fixture
def receiver():
    with GameControllerReceiver(GameControllerAddress("127.0.0.1", free_udp_port()),
                                FakeClock()) as rx:
        yield rx


def _partial() -> bytes:
    """A Referee with its time and stage only (the rest missing)."""
    from fieldlink import ssl_gc_referee_message_pb2 as pb

    return pb.Referee(packet_timestamp=1, stage=1).SerializePartialToString()


def test_round_trip_in_si_and_our_frame() -> None:
    data = _packet("BALL_PLACEMENT_BLUE", 7, score=(2, 1), stage_time_left_s=61.5,
                   designated_position=(1.2, -0.4), next_command="FORCE_START",
                   source="gc-1", red_cards=(0, 1), yellow_card_left_s=((30.0, 4.5), ()))
    rx = GameControllerReceiver(GameControllerAddress("127.0.0.1", free_udp_port()),
                                FakeClock(), turned=True)
    with rx:
        state = rx.take(data, "10.0.0.9", 1234)
    assert (state.stage, state.command, state.command_counter) == \
        ("NORMAL_FIRST_HALF", "BALL_PLACEMENT_BLUE", 7)
    assert state.score == (2, 1) and state.stage_time_left_s == pytest.approx(61.5)
    assert state.designated_position == pytest.approx((-1.2, 0.4))  # turned by π
    assert state.next_command == "FORCE_START" and state.source == "gc-1"
    assert state.blue.yellow_card_left_s == (30.0, 4.5) and state.blue.cards_in_force == 2
    assert state.yellow.red_cards == 1 and state.yellow.cards_in_force == 1
    assert state.command_ms == state.received_ms == 1234


def _bad_datagrams() -> list[tuple[str, str, bytes]]:
    good = _packet()
    return [
        ("bad_protobuf", "junk bytes", b"\xff\xfe not a packet \x00"),
        ("bad_protobuf", "a packet cut short", good[:-3]),
        ("missing_field", "an empty datagram", b""),
        ("missing_field", "time and stage only", _partial()),
        ("unknown_command", "command 99", _with_unknown(good, "command", 4, 99)),
        ("unknown_stage", "stage 42", _with_unknown(good, "stage", 2, 42)),
        ("bad_position", "a placement without a position", _packet("BALL_PLACEMENT_YELLOW")),
        ("bad_position", "a position 10 km away",
         _packet("BALL_PLACEMENT_BLUE", designated_position=(10_000.0, 0.0))),
        ("bad_position", "a NaN position",
         _packet("BALL_PLACEMENT_BLUE", designated_position=(math.nan, 0.0))),
    ]


@pytest.mark.parametrize("reason, what, data", _bad_datagrams(),
                         ids=[w for _, w, _ in _bad_datagrams()])
def test_a_bad_datagram_is_refused_with_its_reason(reason, what, data) -> None:
    from fieldlink.game_controller import check_packet

    with pytest.raises(GameControllerPacketError) as caught:
        check_packet(decode(data))
    assert caught.value.reason == reason and reason in DROP_REASONS


def test_stale_and_out_of_order_counters_are_refused(receiver) -> None:
    receiver.take(_packet("STOP", 5), "a", 0)
    receiver.take(_packet("STOP", 5), "a", 100)  # the same command again: fine
    for data in (_packet("STOP", 4), _packet("FORCE_START", 5)):
        with pytest.raises(GameControllerPacketError) as caught:
            receiver.take(data, "a", 200)
        assert caught.value.reason == "stale_counter"
    state = receiver.take(_packet("FORCE_START", 6), "a", 300)
    assert state.command == "FORCE_START" and state.command_ms == 300
    assert receiver.take(_packet("FORCE_START", 6), "a", 400).command_ms == 300
    assert receiver.counters.commands == {"STOP": 1, "FORCE_START": 1}


def test_the_counter_wraps() -> None:
    assert counter_behind(5, 6) and not counter_behind(6, 5) and not counter_behind(5, 5)
    assert not counter_behind(0, COUNTER_MODULUS - 1)  # 0 follows 2^32 - 1
    assert counter_behind(COUNTER_MODULUS - 1, 0)


def test_another_source_is_refused_until_the_first_falls_silent(receiver) -> None:
    receiver.take(_packet("STOP", 9, source="gc-a"), "10.0.0.1", 0)
    with pytest.raises(GameControllerPacketError) as caught:
        receiver.take(_packet("HALT", 10, source="gc-b"), "10.0.0.2", 500)
    assert caught.value.reason == "other_source"
    with pytest.raises(GameControllerPacketError):  # no identifier: the sender's address
        receiver.take(_packet("HALT", 10), "10.0.0.2", 600)
    later = int(SOURCE_TIMEOUT_S * 1000) + 1
    state = receiver.take(_packet("HALT", 1, source="gc-b"), "10.0.0.2", later)  # restarted
    assert state.command == "HALT" and state.source == "gc-b"
    assert receiver.counters.source_changes == 1


def test_over_the_loopback_bad_packets_are_dropped_and_counted() -> None:
    address = loopback_referee_address()
    clock = FakeClock()
    with GameControllerReceiver(address, clock) as rx, GameControllerPublisher(address) as tx:
        bad = _bad_datagrams()
        tx.send_bytes(_packet("STOP", 3))
        for _, _, data in bad:
            tx.send_bytes(data)
        tx.send_bytes(_packet("HALT", 2))  # out of order
        tx.send_bytes(_packet("FORCE_START", 4))
        states = []
        assert wait_for(lambda: states.extend(rx.poll()) or
                        rx.counters.datagrams == len(bad) + 3)
        assert [s.command for s in states] == ["STOP", "FORCE_START"]
        expected: dict[str, int] = {}
        for reason, _, _ in bad:
            expected[reason] = expected.get(reason, 0) + 1
        expected["stale_counter"] = 1
        assert rx.counters.dropped == expected
        assert rx.counters.bad == len(bad) + 1 and rx.counters.accepted == 2
        assert rx.state.command == "FORCE_START" and tx.send_errors == 0
