"""The Ball Handling Control task (Sec. 3): dribbler backspin and when to kick."""

from mypy_extensions import mypyc_attr

from controllers.hal import NativeHal
from controllers.packets import KICK_NONE, KICK_NOW, KICK_ON_BALL

DRIBBLER_DIGITS = 9  # the packet's dribbler digit 0..9 maps to duty digit / 9


@mypyc_attr(serializable=True)  # pickles without calling __init__
class BallHandler:
    """Holds the last ball-handling command and carries it out once per period.

    Kick command 1 fires once at the commanded force; 2 arms the kicker and fires as soon
    as the ball sensor sees the ball, then disarms; 0, or force 0, cancels a pending kick.
    """

    __slots__ = ("kick_force", "kick_command", "dribbler", "possession", "_fire", "_armed")

    def __init__(self) -> None:
        self.kick_force = 0  # last commanded, for the status packet
        self.kick_command = KICK_NONE
        self.dribbler = 0
        self.possession = False  # the ball sensor at the last run
        self._fire = False
        self._armed = False

    @property
    def armed(self) -> bool:
        """True while a kick-on-ball command waits for the ball."""
        return self._armed

    def command(self, kick_force: int, kick_command: int, dribbler: int) -> None:
        """Take the ball-handling part of a command packet (overwriting the last one)."""
        self.kick_force = kick_force
        self.kick_command = kick_command
        self.dribbler = dribbler
        kicks = kick_force > 0
        self._fire = kicks and kick_command == KICK_NOW
        self._armed = kicks and kick_command == KICK_ON_BALL

    def run(self, hal: NativeHal) -> None:
        """One period: read the ball sensor, drive the dribbler, fire the kicker if due
        (``hal``: the firmware's, native; any other ``Hal`` through ``native_hal``)."""
        self.possession = possession = hal.read_ball_sensor()
        hal.set_dribbler(self.dribbler / DRIBBLER_DIGITS)
        if self._fire or (self._armed and possession):
            self._fire = self._armed = False
            hal.fire_kicker(self.kick_force)
