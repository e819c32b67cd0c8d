"""The Bluetooth link's parameters (see ``ubot_env.bluetooth_link``), in plain Python.

``ubot_env.bluetooth_link`` may be compiled by mypyc (``ubot_compiled.build``); a parameter
class that users build keeps its own validation here either way. ``ubot_env.bluetooth_link``
re-exports it.
"""

from __future__ import annotations

from dataclasses import dataclass

from controllers.param_checks import require, require_int, require_range

BITS_PER_BYTE = 10  # UART 8N1: start + 8 data + stop


@dataclass(frozen=True)
class LinkParams:
    baud: int = 115200  # bit/s; ubot_env.bluetooth_link's module docstring says why
    # One way through an HC-05-class Bluetooth 2.0 serial-port (SPP) bridge: the radio
    # sends in 0.625 ms slots, but a module's UART buffering and the stacks at both ends
    # add tens of ms. Free2move's module FAQ: ~25-40 ms for the first packet of a burst;
    # packets sent every 10 ms to an RN-41 arrived 10-20 ms apart (SparkFun forum). Ours:
    # 10 ms plus uniform 0-20 ms, in order (SPP is a stream).
    latency_ms: int = 10  # ms
    jitter_ms: int = 20  # ms; each write adds uniform [0, jitter]
    loss: float = 0.0  # probability a write is lost whole (in the good state, with bursts)
    corruption: float = 0.0  # probability each byte has one bit flipped
    # Gilbert-Elliott bursts: per write, the chance that a burst begins (good -> bad) and
    # that it ends (bad -> good, so bursts last 1/burst_end writes on average), and the
    # loss in a burst. burst_start = 0: no bursts, no extra random draws.
    burst_start: float = 0.0  # probability per write
    burst_end: float = 0.1  # probability per write; mean burst 10 writes (~0.2 s of status)
    burst_loss: float = 1.0  # probability a write in a burst is lost
    # The radio dies for good this long after the first write since the last reset (in
    # either direction: for an Arena, the team server's first command). None: never.
    dies_after_ms: int | None = None  # ms

    def __post_init__(self) -> None:
        require_int(self, "baud", 300, 10_000_000)
        require_int(self, "latency_ms", 0, 10_000)
        require_int(self, "jitter_ms", 0, 10_000)
        require_range(self, "loss", 0.0, 1.0)
        require_range(self, "corruption", 0.0, 1.0)
        require_range(self, "burst_start", 0.0, 1.0)
        require_range(self, "burst_end", 0.0, 1.0)
        require_range(self, "burst_loss", 0.0, 1.0)
        require(self, "burst_end", self.burst_end > 0.0 or self.burst_start == 0.0,
                "must be > 0 when burst_start is (a burst would never end)")
        if self.dies_after_ms is not None:
            require_int(self, "dies_after_ms", 0)

    @property
    def mean_loss(self) -> float:
        """Long-run fraction of writes lost, bursts included (the chain's stationary mix)."""
        if not self.burst_start:
            return self.loss
        bad = self.burst_start / (self.burst_start + self.burst_end)
        return (1.0 - bad) * self.loss + bad * self.burst_loss

    @property
    def expected_latency_ms(self) -> int:
        """The one-way latency a team server's client adds to vision ages, ms: the radio's
        latency, half its jitter, and a 37-byte command's time on the wire."""
        return self.latency_ms + self.jitter_ms // 2 + self.transmit_us(37) // 1000

    def transmit_us(self, n_bytes: int) -> int:
        """Time on the wire for ``n_bytes``, µs (rounded up)."""
        return -(-n_bytes * BITS_PER_BYTE * 1_000_000 // self.baud)
