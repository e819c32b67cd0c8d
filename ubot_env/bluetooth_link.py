"""The Bluetooth serial link between the team server and one robot: a byte pipe per direction.

Bytes leave at the UART's baud rate (10 bits per byte: start, 8 data, stop),
queue behind each other, and arrive after the radio's latency, in order (SPP
is a stream). A write can be lost whole (a dropped radio frame) and single
bytes can be corrupted (a flipped bit), each with its own probability; what
the receiver makes of that is the packet parser's business.

Faults for reliability tests (issue 9; all off by default): losses that come in
bursts (a Gilbert-Elliott chain: each write moves the channel between a good
state, losing ``loss``, and a bad one, losing ``burst_loss``), and a radio that
dies for good ``dies_after_ms`` after the link's first write (a flat battery, a
module out of range). ``BluetoothLink.alive = False`` kills it at any moment.

Default baud: 115200. The paper's 60 commands/s of 37 bytes need
60·37·10 = 22.2 kbit/s, and the 33-byte status every 20 ms needs 16.5 kbit/s
the other way; 9600 (an HC-05's factory rate) would cap commands at 26/s,
38400 would run at 58 % load. 115200 is the usual rate such modules are set to,
runs the paper's traffic at 19 % load, and leaves room for tuning frames.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Final

import numpy as np
from mypy_extensions import mypyc_attr

from ubot_env.link_params import BITS_PER_BYTE, LinkParams  # noqa: F401 - re-exported
from ubot_env.random_draws import IntegerDraws, draws_for

NEVER_US: Final = 1 << 62  # µs; "no bytes in flight", later than any simulation time


@mypyc_attr(serializable=True)  # pickles without calling __init__
class LinkChannel:
    """One direction of the link. Times are integer µs so nothing drifts.

    ``next_arrival_us`` (read-only) is when the oldest write in flight arrives, or
    ``NEVER_US`` with none: a reader polling every substep checks it before calling
    :meth:`receive`, which would return b"" before then.

    ``taps`` is a sniffer: each is called with (µs, bytes) for every write handed to
    the radio, before loss or corruption (for debugging, recording and tests).
    """

    def __init__(self, params: LinkParams, rng: np.random.Generator) -> None:
        self.params = params  # the setter below keeps the fields send() reads
        self.rng = rng
        self._draws: IntegerDraws | None = None
        self._queue: deque[tuple[int, bytes]] = deque()  # (arrival µs, bytes)
        self._wire_free_us = 0
        self._last_arrival_us = 0
        self.next_arrival_us = NEVER_US
        self.alive = True  # a dead channel swallows every write
        self.in_burst = False  # the Gilbert-Elliott chain's state
        # When the radio dies (µs), set by the first write when params.dies_after_ms; a
        # one-item list so that BluetoothLink's two directions can share it (no cycle).
        self.death_us = [NEVER_US]
        self.bytes_sent = 0
        self.writes_lost = 0
        self.bytes_corrupted = 0
        self.taps: list[Callable[[int, bytes], None]] = []

    @property
    def params(self) -> LinkParams:
        return self._params

    @params.setter
    def params(self, params: LinkParams) -> None:
        # The fields each write reads, kept native (a LinkParams field is a read by name).
        self._params = params
        self._baud = params.baud
        self._latency_ms = params.latency_ms
        self._jitter_ms = params.jitter_ms
        self._loss = params.loss
        self._corruption = params.corruption
        self._burst_start = params.burst_start
        self._burst_end = params.burst_end
        self._burst_loss = params.burst_loss
        self._dies_after_ms = params.dies_after_ms

    def reset(self, rng: np.random.Generator | None = None) -> None:
        if rng is not None:
            self.rng = rng
        self._queue.clear()
        self._wire_free_us = 0
        self._last_arrival_us = 0
        self.next_arrival_us = NEVER_US
        self.alive = True
        self.in_burst = False
        self.death_us[0] = NEVER_US
        self.bytes_sent = self.writes_lost = self.bytes_corrupted = 0


    def idle_at_us(self, now_us: int) -> bool:
        """Whether the UART has finished sending everything written before ``now_us``."""
        return self._wire_free_us <= now_us

    def backlog_us(self, now_us: int) -> int:
        return max(0, self._wire_free_us - now_us)

    def send(self, now_us: int, data: bytes) -> None:
        if not data:
            return
        if self.taps:
            for tap in self.taps:
                tap(now_us, data)
        n_bytes = len(data)
        start = self._wire_free_us if self._wire_free_us > now_us else now_us
        # LinkParams.transmit_us, inline: two packets a period per robot come through here.
        self._wire_free_us = start - (-n_bytes * BITS_PER_BYTE * 1_000_000 // self._baud)
        self.bytes_sent += n_bytes
        rng = self.rng
        draws = self._draws = draws_for(self._draws, rng)  # set up once per generator
        if self._dies_after_ms is not None:
            death = self.death_us
            if death[0] == NEVER_US:  # the first write since reset, either way
                death[0] = now_us + 1000 * self._dies_after_ms
            if now_us >= death[0]:
                self.alive = False
        if self._burst_start:
            # Gilbert-Elliott: the chain steps once per write, then the state's loss applies.
            self.in_burst = (draws.random() >= self._burst_end if self.in_burst
                             else draws.random() < self._burst_start)
            loss = self._burst_loss if self.in_burst else self._loss
        else:
            loss = self._loss
        if not self.alive or (loss and draws.random() < loss):  # rng.random()
            self.writes_lost += 1
            return
        if self._corruption:
            hit = np.flatnonzero(rng.random(len(data)) < self._corruption)
            if hit.size:
                raw = bytearray(data)
                bits = rng.integers(0, 8, hit.size)
                for i, b in zip(hit, bits, strict=True):
                    raw[i] ^= 1 << int(b)
                data = bytes(raw)
                self.bytes_corrupted += int(hit.size)
        latency_ms = self._latency_ms
        if self._jitter_ms:
            latency_ms += draws.integer(self._jitter_ms + 1)  # int(rng.integers(0, jitter + 1))
        latency_us = 1000 * latency_ms
        arrival = self._wire_free_us + latency_us
        if arrival < self._last_arrival_us:  # a stream: in order
            arrival = self._last_arrival_us
        self._last_arrival_us = arrival
        if not self._queue:
            self.next_arrival_us = arrival  # arrivals never decrease: the head stays first
        self._queue.append((arrival, data))

    def receive(self, now_us: int) -> bytes:
        """Everything that has arrived by ``now_us`` (b"" when nothing has)."""
        if self.next_arrival_us > now_us:
            return b""
        q = self._queue
        chunks = []
        while q and q[0][0] <= now_us:
            chunks.append(q.popleft()[1])
        self.next_arrival_us = q[0][0] if q else NEVER_US
        return b"".join(chunks)


@mypyc_attr(serializable=True)  # pickles without calling __init__
class BluetoothLink:
    """Both directions between the team server and one robot."""

    def __init__(self, params: LinkParams, rng: np.random.Generator) -> None:
        self.params = params
        self.to_robot = LinkChannel(params, rng)
        self.to_server = LinkChannel(params, rng)
        self.to_server.death_us = self.to_robot.death_us  # one radio: one death

    @property
    def alive(self) -> bool:
        return self.to_robot.alive and self.to_server.alive

    @alive.setter
    def alive(self, value: bool) -> None:
        """Kill (False) or restore the radio in both directions."""
        self.to_robot.alive = self.to_server.alive = bool(value)

    def reset(self, rng: np.random.Generator | None = None) -> None:
        self.to_robot.reset(rng)
        self.to_server.reset(rng)
