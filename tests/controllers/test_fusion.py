"""Delayed-vision fusion (Sec. 3.2): the log, the correction, and its edge cases."""

import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.fusion import (
    APPLIED,
    OUT_OF_ORDER,
    REPEAT,
    TOO_OLD,
    VisionDelayLog,
)

PERIOD_MS = 20
CAPACITY = 52  # FirmwareConfig().log_capacity
VISION_ERROR = 0.005  # m, the paper's "less than 5 mm"
HEADING_ERROR = math.radians(0.5)


def _step(pose: tuple[float, float, float], v: float, omega: float,
          dt: float) -> tuple[float, float, float]:
    x, y, theta = pose
    mid = theta + 0.5 * omega * dt
    return (x + v * dt * math.cos(mid), y + v * dt * math.sin(mid), theta + omega * dt)


@settings(max_examples=40, deadline=None)
@given(delay_ms=st.integers(0, 999), seed=st.integers(0, 2**16))
def test_delayed_vision_brings_drifting_odometry_back_to_the_truth(delay_ms: int,
                                                                   seed: int) -> None:
    rng = random.Random(seed)
    log = VisionDelayLog(CAPACITY, repeat_window_ms=40)
    truth = odometry = (0.3, -0.2, 0.4)
    in_flight: list[tuple[int, int, tuple[float, float, float]]] = []  # (arrival, capture, V)
    moving_ms, still_ms = 6000, 1500
    for k in range((moving_ms + still_ms) // PERIOD_MS + 1):
        now = k * PERIOD_MS
        if k:
            v, omega = (0.9, 0.7) if now <= moving_ms else (0.0, 0.0)
            truth = _step(truth, v, omega, 0.02)
            # Odometry: 4 % long on distance and a heading bias while the wheels turn.
            odometry = _step(odometry, 1.04 * v, omega + (0.03 if v else 0.0), 0.02)
        log.record(now, *odometry)
        r = 0.0045 * math.sqrt(rng.random())  # vision noise: inside a 4.5 mm disc
        a = rng.uniform(-math.pi, math.pi)
        seen = (truth[0] + r * math.cos(a), truth[1] + r * math.sin(a),
                math.remainder(truth[2] + rng.uniform(-HEADING_ERROR, HEADING_ERROR),
                               2 * math.pi))
        in_flight.append((now + delay_ms, now, seen))
        while in_flight and in_flight[0][0] <= now:
            _, capture, frame = in_flight.pop(0)
            assert log.fuse(capture, *frame) == APPLIED
    fused = log.corrected(*odometry)
    assert math.dist(fused[:2], truth[:2]) < VISION_ERROR
    assert abs(math.remainder(fused[2] - truth[2], 2 * math.pi)) < HEADING_ERROR + 1e-9
    assert math.dist(odometry[:2], truth[:2]) > 0.2  # dead reckoning alone is far off


def _still_log(pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
               until_ms: int = 1000) -> VisionDelayLog:
    log = VisionDelayLog(CAPACITY, repeat_window_ms=40)
    for now in range(0, until_ms + 1, PERIOD_MS):
        log.record(now, *pose)
    return log


def test_the_fix_holds_at_the_capture_time_so_reapplying_changes_nothing() -> None:
    log = VisionDelayLog(CAPACITY, repeat_window_ms=40)
    for k in range(30):  # driving along x at 1 m/s, odometry 10 % short
        log.record(k * PERIOD_MS, 0.9 * 0.02 * k, 0.0, 0.0)
    frame = (0.25, 0.01, 0.02)
    assert log.fuse(310, *frame) == APPLIED
    assert log.corrected(*log.odometry_at(310)) == pytest.approx(frame, abs=1e-12)
    correction = log.correction
    assert log.fuse(310, *frame) == REPEAT
    assert log.correction == correction


def test_a_repeat_with_jittered_capture_time_is_ignored() -> None:
    log = _still_log()
    assert log.fuse(500, 0.1, 0.2, 0.3) == APPLIED
    assert log.fuse(530, 0.1, 0.2, 0.3) == REPEAT  # resent, age read 30 ms differently
    assert log.fuse(560, 0.1, 0.2, 0.3) == APPLIED  # a new frame that happens to agree
    assert log.ignored[REPEAT] == 1 and log.applied == 2


def test_out_of_order_frames_are_ignored_and_counted() -> None:
    log = _still_log()
    assert log.fuse(600, 0.1, 0.0, 0.0) == APPLIED
    correction = log.correction
    assert log.fuse(580, 0.5, 0.5, 0.5) == OUT_OF_ORDER
    assert log.fuse(600, 0.5, 0.5, 0.5) == OUT_OF_ORDER  # no later than the newest
    assert log.correction == correction
    assert log.ignored[OUT_OF_ORDER] == 2


def test_too_old_frames_are_rejected_once_initialised() -> None:
    log = _still_log(until_ms=3000)  # 52 entries: 1980..3000 ms
    assert log.fuse(1000, 0.0, 0.0, 0.0) == APPLIED  # the first frame, though too old
    for now in range(3020, 4001, PERIOD_MS):
        log.record(now, 0.0, 0.0, 0.0)  # now 2980..4000 ms
    correction = log.correction
    assert log.fuse(2000, 0.3, 0.3, 0.0) == TOO_OLD  # newer than the fix, older than the log
    assert log.correction == correction
    assert log.ignored[TOO_OLD] == 1
    assert log.fuse(2990, 0.3, 0.3, 0.0) == APPLIED  # inside the log again


def test_the_first_frame_initialises_the_pose_even_if_older_than_the_log() -> None:
    log = VisionDelayLog(CAPACITY, repeat_window_ms=40)
    log.record(0, 0.0, 0.0, 0.0)  # the boot guess
    log.record(20, 0.01, 0.0, 0.0)
    assert not log.initialised
    assert log.fuse(-500, 2.0, 1.0, math.pi / 2) == APPLIED  # captured before boot
    assert log.initialised
    # The oldest entry stood in for the capture time; the 1 cm since is rotated along.
    assert log.corrected(0.01, 0.0, 0.0) == pytest.approx((2.0, 1.01, math.pi / 2))


def test_when_vision_stops_dead_reckoning_carries_on_under_the_last_correction() -> None:
    log = _still_log()
    log.fuse(1000, 1.0, 1.0, math.pi / 2)  # robot at odometry origin is really at (1, 1)
    # Odometry then says 0.5 m forward (+x in its frame): truly +y in the world.
    for k in range(1, 26):
        log.record(1000 + k * PERIOD_MS, 0.02 * k, 0.0, 0.0)
    assert log.corrected(0.5, 0.0, 0.0) == pytest.approx((1.0, 1.5, math.pi / 2))


def test_the_log_interpolates_between_entries() -> None:
    log = VisionDelayLog(CAPACITY, repeat_window_ms=40)
    log.record(0, 0.0, 0.0, 3.1)
    log.record(20, 0.2, -0.1, 3.3)  # headings are continuous (unwrapped) in the log
    assert log.odometry_at(5) == pytest.approx((0.05, -0.025, 3.15))
    assert log.odometry_at(-1) is None
    assert log.odometry_at(25) == pytest.approx((0.2, -0.1, 3.3))  # never extrapolates


def test_headings_wrap_through_the_correction() -> None:
    log = _still_log(pose=(0.0, 0.0, 3.2))  # odometry heading just past +pi
    log.fuse(1000, 0.0, 0.0, -3.0)  # vision: wrapped, a little further CCW
    assert log.corrected(0.0, 0.0, 3.2)[2] == pytest.approx(-3.0)
    assert log.corrected(0.0, 0.0, 3.2 + 0.5)[2] == pytest.approx(-2.5)


def test_the_ring_buffer_keeps_the_last_capacity_entries() -> None:
    log = VisionDelayLog(4, repeat_window_ms=0)
    for k in range(10):
        log.record(k * PERIOD_MS, float(k), 0.0, 0.0)
    assert log.oldest() == (6.0, 0.0, 0.0)
    assert log.odometry_at(110) is None
    assert log.odometry_at(130)[0] == pytest.approx(6.5)
    log.record(180, 99.0, 0.0, 0.0)  # the same time again replaces the newest entry
    assert log.odometry_at(180)[0] == 99.0
    assert log.oldest() == (6.0, 0.0, 0.0)


def _odometry_at_by_walking_back(log: VisionDelayLog, t_ms: int):
    """The log lookup the plain way: walk back from the newest entry (the reference for
    odometry_at's bisection)."""
    times, xs, ys, thetas = log._t, log._x, log._y, log._theta
    newer = log._head
    if not log._size:
        return None
    if t_ms >= times[newer]:
        return (xs[newer], ys[newer], thetas[newer])
    for _ in range(log._size - 1):
        older = (newer - 1) % log._capacity
        if times[older] <= t_ms:
            f = (t_ms - times[older]) / (times[newer] - times[older])
            return (xs[older] + f * (xs[newer] - xs[older]),
                    ys[older] + f * (ys[newer] - ys[older]),
                    thetas[older] + f * (thetas[newer] - thetas[older]))
        newer = older
    return None


@settings(max_examples=60, deadline=None)
@given(capacity=st.integers(2, 60), steps=st.lists(st.sampled_from([0, 1, 2, 7, 20, 20, 40]),
                                                   max_size=150),
       queries=st.lists(st.integers(-1600, 10), min_size=1, max_size=20))
def test_odometry_at_bisects_to_the_entries_walking_back_finds(capacity, steps, queries):
    log = VisionDelayLog(capacity, repeat_window_ms=40)
    t = 0
    for k, dt in enumerate(steps):
        t += dt
        log.record(t, 0.01 * k, -0.02 * k, 0.3 * k)
        for q in queries:
            assert log.odometry_at(t + q) == _odometry_at_by_walking_back(log, t + q)
