"""The Bluetooth serial link between the team server and one robot: a byte pipe per direction.

Bytes leave at the UART's baud rate (10 bits per byte: start, 8 data, stop),
queue behind each other, and arrive after the radio's latency, in order (SPP
is a stream). A write can be lost whole (a dropped radio frame) and single
bytes can be corrupted (a flipped bit), each with its own probability; what
the receiver makes of that is the packet parser's business.

Default baud: 115200. The paper's 60 commands/s of 37 bytes need
60·37·10 = 22.2 kbit/s, and the 33-byte status every 20 ms needs 16.5 kbit/s
the other way; 9600 (an HC-05's factory rate) would cap commands at 26/s,
38400 would run at 58 % load. 115200 is the usual rate such modules are set to,
runs the paper's traffic at 19 % load, and leaves room for tuning frames.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ubot_env.config import require_int, require_range

BITS_PER_BYTE = 10  # UART 8N1: start + 8 data + stop


@dataclass(frozen=True)
class LinkParams:
    baud: int = 115200  # bit/s; see the module docstring for why
    latency_ms: int = 8  # ms; ours: Bluetooth SPP round trips of 10–30 ms are typical
    jitter_ms: int = 4  # ms; each write adds uniform [0, jitter]
    loss: float = 0.0  # probability a write is lost whole
    corruption: float = 0.0  # probability each byte has one bit flipped

    def __post_init__(self) -> None:
        require_int(self, "baud", 300, 10_000_000)
        require_int(self, "latency_ms", 0, 10_000)
        require_int(self, "jitter_ms", 0, 10_000)
        require_range(self, "loss", 0.0, 1.0)
        require_range(self, "corruption", 0.0, 1.0)

    def transmit_us(self, n_bytes: int) -> int:
        """Time on the wire for ``n_bytes``, µs (rounded up)."""
        return -(-n_bytes * BITS_PER_BYTE * 1_000_000 // self.baud)


class LinkChannel:
    """One direction of the link. Times are integer µs so nothing drifts."""

    def __init__(self, params: LinkParams, rng: np.random.Generator) -> None:
        self.params = params
        self.rng = rng
        self._queue: deque[tuple[int, bytes]] = deque()  # (arrival µs, bytes)
        self._wire_free_us = 0
        self._last_arrival_us = 0
        self.alive = True  # a dead channel swallows every write
        self.bytes_sent = 0
        self.writes_lost = 0
        self.bytes_corrupted = 0

    def reset(self, rng: np.random.Generator | None = None) -> None:
        if rng is not None:
            self.rng = rng
        self._queue.clear()
        self._wire_free_us = 0
        self._last_arrival_us = 0
        self.alive = True
        self.bytes_sent = self.writes_lost = self.bytes_corrupted = 0

    def idle_at_us(self, now_us: int) -> bool:
        """Whether the UART has finished sending everything written before ``now_us``."""
        return self._wire_free_us <= now_us

    def backlog_us(self, now_us: int) -> int:
        return max(0, self._wire_free_us - now_us)

    def send(self, now_us: int, data: bytes) -> None:
        if not data:
            return
        p = self.params
        start = max(now_us, self._wire_free_us)
        self._wire_free_us = start + p.transmit_us(len(data))
        self.bytes_sent += len(data)
        rng = self.rng
        if not self.alive or (p.loss and rng.random() < p.loss):
            self.writes_lost += 1
            return
        if p.corruption:
            hit = np.flatnonzero(rng.random(len(data)) < p.corruption)
            if hit.size:
                raw = bytearray(data)
                bits = rng.integers(0, 8, hit.size)
                for i, b in zip(hit, bits, strict=True):
                    raw[i] ^= 1 << int(b)
                data = bytes(raw)
                self.bytes_corrupted += int(hit.size)
        latency_us = 1000 * (p.latency_ms + (int(rng.integers(0, p.jitter_ms + 1))
                                             if p.jitter_ms else 0))
        arrival = max(self._wire_free_us + latency_us, self._last_arrival_us)  # a stream: in order
        self._last_arrival_us = arrival
        self._queue.append((arrival, data))

    def receive(self, now_us: int) -> bytes:
        """Everything that has arrived by ``now_us`` (b"" when nothing has)."""
        q = self._queue
        if not q or q[0][0] > now_us:
            return b""
        chunks = []
        while q and q[0][0] <= now_us:
            chunks.append(q.popleft()[1])
        return b"".join(chunks)


class BluetoothLink:
    """Both directions between the team server and one robot."""

    def __init__(self, params: LinkParams, rng: np.random.Generator) -> None:
        self.params = params
        self.to_robot = LinkChannel(params, rng)
        self.to_server = LinkChannel(params, rng)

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
