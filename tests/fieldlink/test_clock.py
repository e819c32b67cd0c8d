"""The field's clock: integer ms of the monotonic clock, times a speed factor."""

import time

import pytest

from fieldlink.clock import ScaledClock


@pytest.mark.parametrize("speed", [1.0, 4.0])
def test_clock_counts_ms_at_its_speed(speed) -> None:
    clock = ScaledClock(speed, start_ms=1000)
    assert 1000 <= clock.now_ms() < 1000 + 5 * speed
    t0, real0 = clock.now_ms(), time.monotonic()
    clock.sleep_until(t0 + int(100 * speed))  # 0.1 s of real time
    elapsed = time.monotonic() - real0
    assert clock.now_ms() >= t0 + int(100 * speed)
    assert 0.09 <= elapsed < 0.5


def test_sleep_until_a_past_time_returns_at_once() -> None:
    clock = ScaledClock()
    start = time.monotonic()
    clock.sleep_until(clock.now_ms() - 50)
    assert time.monotonic() - start < 0.01


@pytest.mark.parametrize("speed", [0, -1.0, 1000.0, "fast"])
def test_clock_refuses_a_silly_speed(speed) -> None:
    with pytest.raises(ValueError):
        ScaledClock(speed)
