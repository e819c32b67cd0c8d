"""The Ball Handling Control task on its own."""

from controllers.ball import BallHandler
from controllers.hal import native_hal
from controllers.packets import KICK_NONE, KICK_NOW, KICK_ON_BALL


class _BallHal:
    def __init__(self) -> None:
        self.ball = False
        self.dribbler = -1.0
        self.kicks: list[int] = []

    def read_ball_sensor(self) -> bool:
        return self.ball

    def set_dribbler(self, duty: float) -> None:
        self.dribbler = duty

    def fire_kicker(self, level: int) -> None:
        self.kicks.append(level)


def test_dribbler_duty_is_the_digit_over_nine() -> None:
    hal = _BallHal()
    handler = BallHandler()
    for digit in range(10):
        handler.command(0, KICK_NONE, digit)
        handler.run(native_hal(hal))  # type: ignore[arg-type]
        assert hal.dribbler == digit / 9


def test_kick_now_fires_on_the_next_run_only() -> None:
    hal = _BallHal()
    handler = BallHandler()
    handler.command(4, KICK_NOW, 0)
    for _ in range(5):
        handler.run(native_hal(hal))  # type: ignore[arg-type]
    assert hal.kicks == [4]
    assert handler.kick_command == KICK_NOW  # still reported as the last command


def test_kick_on_ball_stays_armed_until_the_ball_arrives() -> None:
    hal = _BallHal()
    handler = BallHandler()
    handler.command(8, KICK_ON_BALL, 5)
    for _ in range(5):
        handler.run(native_hal(hal))  # type: ignore[arg-type]
    assert handler.armed and hal.kicks == [] and not handler.possession
    hal.ball = True
    handler.run(native_hal(hal))  # type: ignore[arg-type]
    handler.run(native_hal(hal))  # type: ignore[arg-type]
    assert hal.kicks == [8] and not handler.armed and handler.possession


def test_a_new_command_overwrites_a_pending_kick() -> None:
    hal = _BallHal()
    handler = BallHandler()
    handler.command(8, KICK_ON_BALL, 0)
    handler.command(8, KICK_NONE, 0)
    hal.ball = True
    handler.run(native_hal(hal))  # type: ignore[arg-type]
    handler.command(0, KICK_NOW, 0)  # force 0: no kick
    handler.run(native_hal(hal))  # type: ignore[arg-type]
    assert hal.kicks == []
