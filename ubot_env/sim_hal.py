"""The simulator's side of the firmware's HAL: one robot's hardware, made of the world and a link.

The firmware in ``controllers/`` runs unchanged on top of this: its encoders are
the plant's motor-shaft counters in a 16-bit register that wraps, its clock is
the simulation time since this robot booted, and its UART is one end of a
:class:`~ubot_env.bluetooth_link.BluetoothLink`.
"""

from __future__ import annotations

from typing import Final

from mypy_extensions import mypyc_attr

from controllers.hal import NativeHal
from ubot_env.bluetooth_link import BluetoothLink
from ubot_env.world import World

ENCODER_MASK: Final = 0xFFFF  # the STM32 timers count encoders in 16-bit registers
CLOCK_MASK: Final = 0xFFFFFFFF  # HAL_GetTick() is a uint32


@mypyc_attr(serializable=True)  # pickles without calling __init__
class SimHal(NativeHal):
    """Implements ``controllers.hal.Hal`` for robot ``robot`` of ``world`` (a ``NativeHal``:
    the compiled firmware calls it natively)."""

    __slots__ = ("world", "robot", "link", "boot_ms", "_to_robot", "_to_server", "_clock")

    def __init__(self, world: World, robot: int, link: BluetoothLink, boot_ms: int) -> None:
        self.world = world
        self.robot = robot
        self.link = link
        self.boot_ms = boot_ms  # world time at which this robot powered up
        self._to_robot = link.to_robot
        self._to_server = link.to_server
        self._clock = world.clock

    # millis and link_read run at every tick of every robot, so they read the world's
    # clock from its compiled PlantClock, not from the world's attributes.
    def millis(self) -> int:
        return (self._clock.time_ms - self.boot_ms) & CLOCK_MASK

    # The world's port (World.port), looked up at each call: a world that replaces its
    # duty arrays gives itself a new one.
    def read_encoders(self) -> tuple[int, int, int]:
        c1, c2, c3 = self.world._port.encoder_counts(self.robot)
        return c1 & ENCODER_MASK, c2 & ENCODER_MASK, c3 & ENCODER_MASK

    def read_ball_sensor(self) -> bool:
        return self.world._port.ball_sensor(self.robot)

    def set_motor_duties(self, d1: float, d2: float, d3: float) -> None:
        self.world._port.set_duties(self.robot, d1, d2, d3)

    def set_dribbler(self, duty: float) -> None:
        self.world._port.set_dribbler(self.robot, duty)

    def fire_kicker(self, level: int) -> None:
        self.world.fire_kicker(self.robot, level)

    def link_read(self) -> bytes:
        # Most ticks find nothing: check before calling receive.
        now_us = self._clock.time_ms * 1000
        rx = self._to_robot
        if rx.next_arrival_us > now_us:
            return b""
        return rx.receive(now_us)

    def link_write(self, data: bytes) -> None:
        self._to_server.send(self._clock.time_ms * 1000, data)
