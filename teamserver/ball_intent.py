"""What a team server wants a robot's ball handling to do, in plain Python.

``teamserver.client`` may be compiled by mypyc (``ubot_compiled.build``); this value
class, which users build and the client compares, keeps plain Python's validation and
equality here either way. ``teamserver.client`` re-exports it.
"""

from dataclasses import dataclass

from controllers.packets import KICK_NONE


@dataclass(frozen=True)
class BallIntent:
    """What the robot's ball handling should do: kick force 0..9, kick command, dribbler 0..9."""

    kick_force: int = 0
    kick_command: int = KICK_NONE
    dribbler: int = 0

    def __post_init__(self) -> None:
        for name, top in (("kick_force", 9), ("kick_command", 2), ("dribbler", 9)):
            value = getattr(self, name)
            if not isinstance(value, int) or not 0 <= value <= top:
                raise ValueError(
                    f"BallIntent.{name} must be an integer in 0..{top} (got {value!r})")
