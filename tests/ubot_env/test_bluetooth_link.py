"""The Bluetooth link: baud-rate timing, latency, order, loss, corruption, a dead link."""

import numpy as np
import pytest

from controllers.param_checks import ParameterError
from ubot_env.bluetooth_link import BluetoothLink, LinkChannel, LinkParams

PACKET = b"$+0450-0100+090+0000+0000+000000990.".ljust(37, b"0")


def test_default_baud_carries_the_papers_60_commands_per_second():
    p = LinkParams()
    assert p.transmit_us(37) * 60 < 0.25 * 1_000_000  # under a quarter of the wire's time
    assert LinkParams(baud=9600).transmit_us(37) * 60 > 1_000_000  # 9600 could not


def test_bytes_queue_at_the_baud_rate_and_arrive_after_the_latency():
    ch = LinkChannel(LinkParams(latency_ms=8, jitter_ms=0), np.random.default_rng(0))
    ch.send(0, PACKET)
    ch.send(0, PACKET)  # queued behind the first
    wire = LinkParams().transmit_us(37)
    assert ch.receive(wire + 8000 - 1) == b""
    assert ch.receive(wire + 8000) == PACKET
    assert ch.receive(2 * wire + 8000) == PACKET
    assert not ch.idle_at_us(2 * wire - 1) and ch.idle_at_us(2 * wire)


def test_jitter_never_reorders_the_stream():
    ch = LinkChannel(LinkParams(jitter_ms=20), np.random.default_rng(1))
    sent = [bytes([i]) * 5 for i in range(200)]
    for k, data in enumerate(sent):
        ch.send(k * 1000, data)
    assert ch.receive(10**9) == b"".join(sent)


def test_loss_and_corruption_rates():
    rng = np.random.default_rng(2)
    ch = LinkChannel(LinkParams(loss=0.25, corruption=0.01), rng)
    for k in range(4000):
        ch.send(k * 20000, PACKET)
    assert ch.writes_lost / 4000 == pytest.approx(0.25, abs=0.03)
    assert ch.bytes_corrupted / (3000 * 37) == pytest.approx(0.01, abs=0.003)
    out = ch.receive(10**12)
    assert len(out) == 37 * (4000 - ch.writes_lost)
    assert out != PACKET * (4000 - ch.writes_lost)


def test_a_dead_link_carries_nothing_and_comes_back():
    link = BluetoothLink(LinkParams(), np.random.default_rng(0))
    link.alive = False
    link.to_robot.send(0, PACKET)
    assert link.to_robot.receive(10**9) == b""
    link.alive = True
    link.to_robot.send(10**9, PACKET)
    assert link.to_robot.receive(2 * 10**9) == PACKET


def test_bad_link_values_fail_at_construction():
    with pytest.raises(ParameterError, match="LinkParams.loss"):
        LinkParams(loss=-0.1)
    with pytest.raises(ParameterError, match="LinkParams.baud"):
        LinkParams(baud=0)


def test_new_params_take_effect_at_the_next_write():
    """A channel keeps the fields a write reads; replacing ``params`` replaces them."""
    ch = LinkChannel(LinkParams(jitter_ms=0), np.random.default_rng(3))
    ch.send(0, PACKET)
    assert ch.writes_lost == 0 and ch.params == LinkParams(jitter_ms=0)
    ch.params = LinkParams(loss=1.0, latency_ms=50, jitter_ms=0)
    ch.send(10**6, PACKET)
    assert ch.writes_lost == 1
    ch.params = LinkParams(latency_ms=50, jitter_ms=0)
    ch.send(2 * 10**6, PACKET)
    wire_us = -(-37 * 10 * 1_000_000 // LinkParams().baud)
    assert ch.next_arrival_us == 10_000 + wire_us  # the first write, 10 ms latency
    ch.receive(10**6)
    assert ch.next_arrival_us == 2 * 10**6 + wire_us + 50_000
