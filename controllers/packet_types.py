"""The link packets' values and constants (Tables 1 and 2).

``controllers.packets`` is the codec; the classes users build and compare live here. Both
are compiled with mypyc (``ubot_compiled.build``): the link decodes a packet for every
command and status of every robot, and the firmware and the team server read their fields,
where a plain-Python class cost an interpreted ``__init__`` (about 2,100 instructions) and
an attribute lookup by name at every read. Compiled or not they behave alike: dataclass
equality, ``repr``, ``dataclasses.replace``, pickling. Import them from
``controllers.packets``, which re-exports everything here.
"""

from dataclasses import dataclass
from typing import Any, Final

from mypy_extensions import mypyc_attr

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


# The packets' fields take whatever they are given and leave the check to the encoder (a
# PacketError that names the field): typed Any, so that the compiled class refuses nothing
# at construction that plain Python takes. What each holds is in its comment; decoded
# packets hold exactly that. Not frozen (a frozen dataclass's __init__ costs five times as
# much), and the __init__ written out (a dataclass's own is interpreted code even in a
# compiled class): treat them as values all the same.
@mypyc_attr(serializable=True)  # compiled: pickles without calling __init__
@dataclass(slots=True, init=False)
class CommandPacket:
    """Team server -> robot. Only the parts flagged in ``validity`` carry data."""

    target_x: Any  # float, m, world frame
    target_y: Any  # float, m
    target_theta: Any  # float, rad
    vision_x: Any  # float, m, the vision system's view of this robot
    vision_y: Any  # float, m
    vision_theta: Any  # float, rad
    vision_age: Any  # float, s since the vision frame was captured
    kick_force: Any  # int, 0..9; 0 never kicks
    kick_command: Any  # int: KICK_NONE, KICK_NOW or KICK_ON_BALL
    dribbler: Any  # int, 0..9, duty = digit / 9
    validity: Any  # int: VALID_TARGET | VALID_VISION | VALID_BALL

    def __init__(self, target_x: Any = 0.0, target_y: Any = 0.0, target_theta: Any = 0.0,
                 vision_x: Any = 0.0, vision_y: Any = 0.0, vision_theta: Any = 0.0,
                 vision_age: Any = 0.0, kick_force: Any = 0, kick_command: Any = KICK_NONE,
                 dribbler: Any = 0, validity: Any = 0) -> None:
        self.target_x = target_x
        self.target_y = target_y
        self.target_theta = target_theta
        self.vision_x = vision_x
        self.vision_y = vision_y
        self.vision_theta = vision_theta
        self.vision_age = vision_age
        self.kick_force = kick_force
        self.kick_command = kick_command
        self.dribbler = dribbler
        self.validity = validity

    @property
    def has_target(self) -> bool:
        return bool(self.validity & VALID_TARGET)

    @property
    def has_vision(self) -> bool:
        return bool(self.validity & VALID_VISION)

    @property
    def has_ball_handling(self) -> bool:
        return bool(self.validity & VALID_BALL)


@mypyc_attr(serializable=True)  # compiled: pickles without calling __init__
@dataclass(slots=True, init=False)
class StatusPacket:
    """Robot -> team server, every 20 ms; every field always holds data."""

    target_x: Any  # float, m, last commanded pose
    target_y: Any  # float, m
    target_theta: Any  # float, rad
    x: Any  # float, m, fused pose
    y: Any  # float, m
    theta: Any  # float, rad
    kick_force: Any  # int, last commanded, 0..9
    kick_command: Any  # int, last commanded, 0..2
    possession: Any  # bool: the ball sensor
    dribbler: Any  # int, last commanded, 0..9

    def __init__(self, target_x: Any, target_y: Any, target_theta: Any, x: Any, y: Any,
                 theta: Any, kick_force: Any, kick_command: Any, possession: Any,
                 dribbler: Any) -> None:
        self.target_x = target_x
        self.target_y = target_y
        self.target_theta = target_theta
        self.x = x
        self.y = y
        self.theta = theta
        self.kick_force = kick_force
        self.kick_command = kick_command
        self.possession = possession
        self.dribbler = dribbler
