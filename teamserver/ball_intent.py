"""What a team server wants a robot's ball handling to do.

A value class that users build and the robot client compares; ``teamserver.client``
re-exports it. Compiled with mypyc (``ubot_compiled.build``): the client builds one at
every change of the ball handling, a few a decision, where the frozen dataclass's
interpreted ``__init__`` and ``__post_init__`` cost more than the rest of the command.
Compiled or not it behaves alike: its own validation (a ValueError naming the field),
equality, hashing and immutability (``teamserver.records.Record``).
"""

from dataclasses import dataclass
from typing import Any, Final

from controllers.packets import KICK_NONE
from teamserver.records import Record


@dataclass(init=False, unsafe_hash=True)
class BallIntent(Record):
    """What the robot's ball handling should do: kick force 0..9, kick command, dribbler 0..9.

    The fields are typed Any and checked here, so that the compiled class refuses exactly
    what plain Python does, with the same error."""

    kick_force: Final[Any]  # int, 0..9
    kick_command: Final[Any]  # int: KICK_NONE, KICK_NOW or KICK_ON_BALL
    dribbler: Final[Any]  # int, 0..9

    def __init__(self, kick_force: Any = 0, kick_command: Any = KICK_NONE,
                 dribbler: Any = 0) -> None:
        _check("kick_force", kick_force, 9)
        _check("kick_command", kick_command, 2)
        _check("dribbler", dribbler, 9)
        self.kick_force = kick_force
        self.kick_command = kick_command
        self.dribbler = dribbler


def _check(name: str, value: Any, top: int) -> None:
    if not isinstance(value, int) or not 0 <= value <= top:
        raise ValueError(f"BallIntent.{name} must be an integer in 0..{top} (got {value!r})")
