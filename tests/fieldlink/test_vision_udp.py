"""The SSL-Vision feed over UDP on the loopback: the simulator's publisher to the receiver."""

import socket

import pytest

from fieldlink.ssl_vision import VisionIds
from fieldlink.vision_udp import VisionAddress, VisionPublisher, VisionReceiver
from tests.fieldlink.field_helpers import loopback_vision_address, multicast_available, wait_for
from ubot_env.params import FieldParams
from ubot_env.vision import VisionFrame


class FakeClock:
    def __init__(self) -> None:
        self.ms = 10_000

    def __call__(self) -> int:
        return self.ms


def _frames(n):
    return [VisionFrame(k + 1, 1000 + 16 * k, 1035 + 16 * k,
                        ((0.001 * k, -0.5, 0.01 * k), None, (1.0, 1.0, -3.0), None),
                        (0.2 + 0.01 * k, 0.1)) for k in range(n)]


def test_the_tests_use_multicast_wherever_the_machine_carries_it() -> None:
    """The feed is tested as SSL tools get it (multicast on the loopback) wherever the
    machine allows, and over unicast only where it does not; the probe's answer holds."""
    from fieldlink.vision_udp import DEFAULT_GROUP
    from tests.fieldlink.field_helpers import _multicast_works, free_udp_port

    works = multicast_available()
    assert _multicast_works(free_udp_port()) == works  # the same answer on a fresh port
    address = loopback_vision_address()
    assert address.host == (DEFAULT_GROUP if works else "127.0.0.1")
    assert address.interface == "127.0.0.1" and address.multicast == works


def test_publisher_to_receiver_round_trip(vision_address: VisionAddress) -> None:
    clock = FakeClock()
    with VisionReceiver(vision_address, VisionIds(), clock) as rx, \
            VisionPublisher(vision_address, VisionIds(), FieldParams(), epoch_s=1.7e9,
                            geometry_every=10) as tx:
        sent = _frames(25)
        for frame in sent:
            tx.publish(frame)
        got = []
        assert wait_for(lambda: got.extend(rx.poll()) or len(got) == len(sent))
        assert [f.frame_number for f in got] == [f.frame_number for f in sent]  # in order
        for f, s in zip(got, sent, strict=True):
            assert f.arrival_ms == clock.ms
            assert f.capture_ms == clock.ms - 35  # the latency the frame had
            assert f.robots[1] is None and f.robots[3] is None
            assert f.robots[0] == pytest.approx(s.robots[0], abs=1e-6)
            assert f.robots[2] == pytest.approx(s.robots[2], abs=1e-6)
            assert f.ball == pytest.approx(s.ball, abs=1e-6)
        assert rx.counters.geometries == 3  # before frames 1, 11 and 21
        assert rx.counters.detections == 25 and rx.counters.bad == 0
        assert rx.geometry.field_params(FieldParams()) == FieldParams()
        assert tx.datagrams == 28 and tx.send_errors == 0


def test_receiver_counts_junk_and_goes_on(vision_address: VisionAddress) -> None:
    with VisionReceiver(vision_address, VisionIds(), FakeClock()) as rx, \
            VisionPublisher(vision_address, VisionIds(), FieldParams()) as tx:
        tx._send(b"not a packet")
        tx.publish(_frames(1)[0])
        got = []
        assert wait_for(lambda: got.extend(rx.poll()) or len(got) == 1)
        assert rx.counters.bad == 1 and rx.counters.geometries == 1


def test_two_listeners_share_the_multicast_feed(vision_address: VisionAddress) -> None:
    if not vision_address.multicast:
        pytest.skip("multicast unavailable here: one unicast listener only")
    with VisionReceiver(vision_address, VisionIds(), FakeClock()) as a, \
            VisionReceiver(vision_address, VisionIds(), FakeClock()) as b, \
            VisionPublisher(vision_address, VisionIds(), FieldParams()) as tx:
        tx.publish(_frames(1)[0])
        got_a, got_b = [], []
        assert wait_for(lambda: got_a.extend(a.poll()) or got_b.extend(b.poll())
                        or (got_a and got_b))


def test_poll_never_waits(vision_address: VisionAddress) -> None:
    with VisionReceiver(vision_address, VisionIds(), FakeClock()) as rx:
        assert rx.poll() == []
        assert rx.sock.gettimeout() == 0.0


def test_vision_address_parsing_and_checks() -> None:
    assert VisionAddress.parse("224.5.23.2:10020") == VisionAddress("224.5.23.2", 10020)
    assert VisionAddress.parse("127.0.0.1").port == 10006
    assert VisionAddress().multicast and not VisionAddress("127.0.0.1").multicast
    for bad in (dict(host="vision.local"), dict(port=0), dict(interface="lo")):
        with pytest.raises(ValueError):
            VisionAddress(**bad)


def test_unicast_works_as_the_fallback() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = VisionAddress("127.0.0.1", port)
    with VisionReceiver(address, VisionIds(), FakeClock()) as rx, \
            VisionPublisher(address, VisionIds(), FieldParams()) as tx:
        tx.publish(_frames(1)[0])
        got = []
        assert wait_for(lambda: got.extend(rx.poll()) or len(got) == 1)
