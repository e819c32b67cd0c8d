"""The hardware abstraction layer: everything the firmware may touch on the board.

The firmware reaches motors, encoders, the ball sensor, the kicker, the Bluetooth UART and
the clock only through this Protocol, so the same code runs against the simulator, a test
fake, or a serial bridge to the STM32 board.
"""

from typing import Protocol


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
