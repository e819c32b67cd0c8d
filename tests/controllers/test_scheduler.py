"""The time-triggered scheduler: order, periods, offsets, overruns, clock wrap."""

import pytest

from controllers.config import TASK_NAMES, FirmwareConfig, Timing
from controllers.firmware import Firmware
from controllers.scheduler import Scheduler, Task


def _recording_table(log: list[tuple[int, str]], clock: list[int],
                     rows: list[tuple[str, int, int]]) -> list[Task]:
    def task(name: str):
        return lambda: log.append((clock[0], name))
    return [Task(name, period, offset, task(name)) for name, period, offset in rows]


def test_tasks_run_at_their_period_and_offset_in_table_order() -> None:
    log: list[tuple[int, str]] = []
    clock = [0]
    rows = [("a", 10, 0), ("b", 10, 3), ("c", 5, 3), ("d", 10, 3), ("e", 2, 1)]
    scheduler = Scheduler(_recording_table(log, clock, rows), tick_ms=2)
    for k in range(1000):
        clock[0] = k
        assert scheduler.tick(k * 2)
    for name, period, offset in rows:
        ticks = [t for t, n in log if n == name]
        assert ticks == list(range(offset, 1000, period))
    # Same tick: table order (b, c, d at tick 3, 13, ...; c alone at 8, 18, ...).
    assert [n for t, n in log if t == 13] == ["b", "c", "d", "e"]
    assert scheduler.overruns == 0 and scheduler.ticks == 999


def test_calls_before_the_next_tick_do_nothing() -> None:
    runs: list[int] = []
    scheduler = Scheduler([Task("t", 1, 0, lambda: runs.append(1))], tick_ms=2)
    for ms in range(0, 100):  # called every millisecond, ticking every 2
        scheduler.tick(ms)
    assert len(runs) == 50
    assert scheduler.now_ms == 98


def test_a_late_tick_counts_an_overrun_and_skips_without_bursting() -> None:
    log: list[tuple[int, str]] = []
    clock = [0]
    scheduler = Scheduler(_recording_table(log, clock, [("p", 10, 0), ("q", 10, 5)]), 2)
    for ms in range(0, 40, 2):
        clock[0] = ms
        scheduler.tick(ms)
    clock[0] = 51
    scheduler.tick(51)  # due at 40: ticks 40..50 missed, the one due at 50 runs late
    assert scheduler.overruns == 1 and scheduler.missed_ticks == 5
    assert scheduler.ticks == 25 and log[-1] == (51, "q")  # tick 25 is q's (offset 5)
    for ms in range(52, 200, 2):  # back on the boot phase: even ms
        clock[0] = ms
        scheduler.tick(ms)
    assert scheduler.overruns == 1
    p_times = [t for t, n in log if n == "p"]
    assert p_times == [0, 20, 60, 80, 100, 120, 140, 160, 180]  # 40 was skipped, not burst


def test_the_hal_clock_may_wrap_at_2_to_the_32() -> None:
    runs: list[int] = []
    scheduler = Scheduler([Task("t", 10, 0, lambda: runs.append(scheduler.now_ms))], 2)
    start = 2**32 - 50
    for k in range(100):
        scheduler.tick((start + 2 * k) & 0xFFFFFFFF)
    assert runs == list(range(0, 200, 20))
    assert scheduler.overruns == 0


def test_phase_is_per_instance() -> None:
    a: list[int] = []
    b: list[int] = []
    sa = Scheduler([Task("t", 10, 2, lambda: a.append(1))], 2)
    sb = Scheduler([Task("t", 10, 2, lambda: b.append(1))], 2)
    for ms in range(0, 200, 2):
        sa.tick(ms)
        if ms >= 6:
            sb.tick(ms)  # booted 6 ms later
    assert sa.ticks == 99 and sb.ticks == 96
    assert len(a) == 10 and len(b) == 10


@pytest.mark.parametrize(("period", "offset"), [(0, 0), (10, 10), (10, -1)])
def test_bad_task_rows_raise(period: int, offset: int) -> None:
    with pytest.raises(ValueError, match="task t"):
        Task("t", period, offset, lambda: None)


def test_the_firmware_table_is_the_paper_s_eight_tasks_in_order() -> None:
    fw = Firmware(_NullHal(), FirmwareConfig())
    assert [t.name for t in fw.tasks] == list(TASK_NAMES)
    assert [t.offset_ticks for t in fw.tasks] == list(range(8))  # one task per tick
    assert {t.period_ticks for t in fw.tasks} == {10}  # every 20 ms


@pytest.mark.parametrize("offsets", [(0, 1, 2, 3, 4, 5, 6, 7), (0, 0, 2, 2, 4, 5, 7, 9)])
def test_the_firmware_touches_the_hardware_on_its_tasks_ticks(offsets: tuple[int, ...]) -> None:
    hal = _NullHal(start_ms=1234)  # boots at an arbitrary time: phase from the first tick
    fw = Firmware(hal, FirmwareConfig(timing=Timing(task_offsets=offsets)))
    for _ in range(10 * 300):
        fw.tick()
        hal.ms += 2
    # The HAL calls each task makes, at its offset, once every 20 ms.
    for call, task in [("read_encoders", "wheel_speed_measurement"),
                       ("set_motor_duties", "wheel_speed_control"),
                       ("read_ball_sensor", "ball_handling"),
                       ("link_write", "send_status")]:
        offset = offsets[TASK_NAMES.index(task)]
        times = [ms - 1234 for ms, c in hal.calls if c == call]
        assert times == list(range(2 * offset, 6000, 20)), call
    # The UART receive interrupt drains the link at every tick, outside the table.
    assert [ms - 1234 for ms, c in hal.calls if c == "link_read"] == list(range(0, 6000, 2))
    assert fw.counters.overruns == 0


class _NullHal:
    """A robot standing still that notes when each HAL call came."""

    def __init__(self, start_ms: int = 0) -> None:
        self.ms = start_ms
        self.calls: list[tuple[int, str]] = []

    def millis(self) -> int:
        return self.ms

    def read_encoders(self) -> tuple[int, int, int]:
        self.calls.append((self.ms, "read_encoders"))
        return (0, 0, 0)

    def read_ball_sensor(self) -> bool:
        self.calls.append((self.ms, "read_ball_sensor"))
        return False

    def set_motor_duties(self, d1: float, d2: float, d3: float) -> None:
        self.calls.append((self.ms, "set_motor_duties"))

    def set_dribbler(self, duty: float) -> None:
        pass

    def fire_kicker(self, level: int) -> None:
        pass

    def link_read(self) -> bytes:
        self.calls.append((self.ms, "link_read"))
        return b""

    def link_write(self, data: bytes) -> None:
        self.calls.append((self.ms, "link_write"))

