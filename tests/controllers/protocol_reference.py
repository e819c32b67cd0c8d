"""A slow, obviously-correct model of the link's framing rules (docs/protocol.md), to check
``controllers.link.FrameParser`` against, and helpers shared by the fuzz tests.

The rules: no start byte occurs inside a frame, so the stream splits at its start bytes
into segments, each one frame attempt. A fixed-length frame is its segment's first bytes;
a tuning frame ends at the first newline within 200 bytes. A segment shorter than its frame
that another start byte ends was cut short (``truncated``); one still open at the end of the
stream is pending. Bytes before the first segment and after each frame are junk.
"""

from dataclasses import dataclass, field

from controllers.packets import (
    COMMAND_LENGTH,
    COMMAND_START,
    STATUS_LENGTH,
    STATUS_START,
    PacketError,
    decode_command,
    decode_status,
)
from controllers.tuning_frames import (
    MAX_TUNING_LENGTH,
    REPLY_OPS,
    REQUEST_OPS,
    TUNING_START,
    decode_tuning,
)

ROBOT_KINDS = {
    COMMAND_START: ("command", COMMAND_LENGTH, decode_command),
    TUNING_START: ("tuning", None, lambda data: decode_tuning(data, REQUEST_OPS)),
}
SERVER_KINDS = {
    STATUS_START: ("status", STATUS_LENGTH, decode_status),
    TUNING_START: ("tuning", None, lambda data: decode_tuning(data, REPLY_OPS)),
}


@dataclass
class Parsed:
    frames: list[object] = field(default_factory=list)
    raw: list[bytes] = field(default_factory=list)  # each decoded frame's own bytes
    ends: list[int] = field(default_factory=list)  # index one past each decoded frame
    ok: dict[str, int] = field(default_factory=dict)
    dropped: dict[str, int] = field(default_factory=dict)
    junk_bytes: int = 0
    pending: bytes | None = None  # the unfinished frame at the end of the stream
    starts: int = 0  # start bytes in the stream


def reference_parse(data: bytes, kinds: dict) -> Parsed:
    out = Parsed(ok={name: 0 for name, _, _ in kinds.values()})
    positions = [i for i, byte in enumerate(data) if byte in kinds]
    out.starts = len(positions)
    out.junk_bytes = positions[0] if positions else len(data)

    def drop(name: str, reason: str) -> None:
        key = f"{name}/{reason}"
        out.dropped[key] = out.dropped.get(key, 0) + 1

    for k, start in enumerate(positions):
        last = k + 1 == len(positions)
        segment = data[start:len(data) if last else positions[k + 1]]
        name, length, decode = kinds[data[start]]
        if length is not None:
            size = length
        else:
            newline = segment.find(b"\n", 1, MAX_TUNING_LENGTH)
            size = newline + 1 if newline >= 0 else None
            if size is None and len(segment) >= MAX_TUNING_LENGTH:
                drop(name, "too_long")
                out.junk_bytes += len(segment) - 1
                continue
        if size is None or len(segment) < size:
            if last:
                out.pending = segment
            else:
                drop(name, "truncated")
            continue
        try:
            frame = decode(segment[:size])
        except PacketError as error:
            drop(name, error.reason)
        else:
            out.ok[name] += 1
            out.frames.append(frame)
            out.raw.append(segment[:size])
            out.ends.append(start + size)
        out.junk_bytes += len(segment) - size
    return out


def mutate(data: bytes, edits: list[tuple[int, int, int]]) -> bytes:
    """Apply edits (op, position, value) in order: 0 set a byte, 1 flip a bit, 2 insert a
    byte, 3 delete bytes, 4 duplicate a run of bytes (a radio frame sent twice)."""
    raw = bytearray(data)
    for op, position, value in edits:
        if not raw and op != 2:
            continue
        i = position % (len(raw) + 1) if op == 2 else position % len(raw)
        if op == 0:
            raw[i] = value & 0xFF
        elif op == 1:
            raw[i] ^= 1 << (value % 8)
        elif op == 2:
            raw[i:i] = bytes([value & 0xFF])
        elif op == 3:
            del raw[i:i + 1 + value % 40]
        else:
            raw[i:i] = raw[i:i + 1 + value % 40]
    return bytes(raw)
