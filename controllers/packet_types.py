"""The link packets' values and constants (Tables 1 and 2), in plain Python.

``controllers.packets`` is the codec, and mypyc may compile it (``ubot_compiled.build``);
the classes users build and compare live here, so they keep plain Python's semantics
(their own validation, dataclass equality) either way. Import them from
``controllers.packets``, which re-exports everything here.
"""

from dataclasses import dataclass
from typing import Final

# Final, and literal: the compiled codec and firmware fold them into their code (a plain
# module global would be a dict lookup at every use).
COMMAND_START: Final = 0x24  # "$"
STATUS_START: Final = 0x23  # "#"
TERMINATOR: Final = 0x2E  # "."
COMMAND_LENGTH: Final = 37
STATUS_LENGTH: Final = 33

KICK_NONE: Final = 0
KICK_NOW: Final = 1
KICK_ON_BALL: Final = 2  # fire as soon as the ball sensor sees the ball

VALID_TARGET: Final = 1  # validity bits of a command
VALID_VISION: Final = 2
VALID_BALL: Final = 4

MAX_MM: Final = 9999
MAX_DEG: Final = 180
MAX_AGE_MS: Final = 999


class PacketError(ValueError):
    """A frame that cannot be encoded or decoded; ``reason`` is one of length, framing,
    syntax, range, checksum or type, for counting dropped frames."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


# Not frozen: a frozen dataclass's __init__ costs five times as much, and one of each is
# built every period. Treat them as values all the same.
@dataclass(slots=True)
class CommandPacket:
    """Team server -> robot. Only the parts flagged in ``validity`` carry data."""

    target_x: float = 0.0  # m, world frame
    target_y: float = 0.0  # m
    target_theta: float = 0.0  # rad
    vision_x: float = 0.0  # m, the vision system's view of this robot
    vision_y: float = 0.0  # m
    vision_theta: float = 0.0  # rad
    vision_age: float = 0.0  # s since the vision frame was captured
    kick_force: int = 0  # 0..9; 0 never kicks
    kick_command: int = KICK_NONE  # KICK_NONE, KICK_NOW or KICK_ON_BALL
    dribbler: int = 0  # 0..9, duty = digit / 9
    validity: int = 0  # VALID_TARGET | VALID_VISION | VALID_BALL

    @property
    def has_target(self) -> bool:
        return bool(self.validity & VALID_TARGET)

    @property
    def has_vision(self) -> bool:
        return bool(self.validity & VALID_VISION)

    @property
    def has_ball_handling(self) -> bool:
        return bool(self.validity & VALID_BALL)


@dataclass(slots=True)
class StatusPacket:
    """Robot -> team server, every 20 ms; every field always holds data."""

    target_x: float  # m, last commanded pose
    target_y: float
    target_theta: float  # rad
    x: float  # m, fused pose
    y: float
    theta: float  # rad
    kick_force: int  # last commanded, 0..9
    kick_command: int  # last commanded, 0..2
    possession: bool  # the ball sensor
    dribbler: int  # last commanded, 0..9
