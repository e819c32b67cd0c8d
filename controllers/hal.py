"""The hardware abstraction layer: everything the firmware may touch on the board.

The firmware reaches motors, encoders, the ball sensor, the kicker, the Bluetooth UART and
the clock only through this Protocol, so the same code runs against the simulator, a test
fake, or a serial bridge to the STM32 board.
"""

from typing import Protocol

from mypy_extensions import mypyc_attr


class Hal(Protocol):
    """One robot's hardware, as the firmware sees it."""

    def millis(self) -> int:
        """Milliseconds since boot; monotonic, uint32 on the MCU, so it may wrap at 2**32."""
        ...

    def read_encoders(self) -> tuple[int, int, int]:
        """Raw 16-bit quadrature counter registers (0..65535) of wheels 1, 2, 3; they wrap."""
        ...

    def read_ball_sensor(self) -> bool:
        """True while the ball sits in the dribbler."""
        ...

    def set_motor_duties(self, d1: float, d2: float, d3: float) -> None:
        """Signed PWM duty of each wheel motor in [-1, 1]; positive spins the robot CCW."""
        ...

    def set_dribbler(self, duty: float) -> None:
        """Dribbler motor duty in [0, 1]."""
        ...

    def fire_kicker(self, level: int) -> None:
        """Fire the solenoid at power level 1..9; ignored by the driver while it recharges."""
        ...

    def link_read(self) -> bytes:
        """Drain the UART receive buffer; b"" when nothing arrived."""
        ...

    def link_write(self, data: bytes) -> None:
        """Queue bytes for the UART transmitter."""
        ...


@mypyc_attr(serializable=True)  # pickles without calling __init__
class NativeHal:
    """``Hal`` as a base class, for HALs that mypyc compiles beside the firmware
    (the simulator's SimHal): the compiled firmware calls a subclass's methods
    natively, where a call through the Protocol goes by name through the interpreter's
    machinery (the firmware makes about 26 HAL calls a period: the clock and the UART at
    every tick). Any other ``Hal`` reaches the firmware wrapped by :func:`native_hal`, which
    calls it through; the behaviour is the same either way."""

    def millis(self) -> int:
        raise NotImplementedError

    def read_encoders(self) -> tuple[int, int, int]:
        raise NotImplementedError

    def read_ball_sensor(self) -> bool:
        raise NotImplementedError

    def set_motor_duties(self, d1: float, d2: float, d3: float) -> None:
        raise NotImplementedError

    def set_dribbler(self, duty: float) -> None:
        raise NotImplementedError

    def fire_kicker(self, level: int) -> None:
        raise NotImplementedError

    def link_read(self) -> bytes:
        raise NotImplementedError

    def link_write(self, data: bytes) -> None:
        raise NotImplementedError


@mypyc_attr(serializable=True)  # pickles without calling __init__
class _ThroughHal(NativeHal):
    """Any ``Hal`` (a test fake, a serial bridge) as a ``NativeHal``: every call goes on
    to it unchanged, arguments and results as they are."""

    __slots__ = ("hal",)

    def __init__(self, hal: Hal) -> None:
        self.hal = hal

    def millis(self) -> int:
        return self.hal.millis()

    def read_encoders(self) -> tuple[int, int, int]:
        return self.hal.read_encoders()

    def read_ball_sensor(self) -> bool:
        return self.hal.read_ball_sensor()

    def set_motor_duties(self, d1: float, d2: float, d3: float) -> None:
        self.hal.set_motor_duties(d1, d2, d3)

    def set_dribbler(self, duty: float) -> None:
        self.hal.set_dribbler(duty)

    def fire_kicker(self, level: int) -> None:
        self.hal.fire_kicker(level)

    def link_read(self) -> bytes:
        return self.hal.link_read()

    def link_write(self, data: bytes) -> None:
        self.hal.link_write(data)


def native_hal(hal: Hal) -> NativeHal:
    """``hal`` itself when it is a ``NativeHal``, otherwise ``hal`` wrapped as one."""
    return hal if isinstance(hal, NativeHal) else _ThroughHal(hal)
