"""Vision server: frame timing, latency, order, noise, drops, profiles."""

import math

import numpy as np
import pytest

from controllers.param_checks import ParameterError
from ubot_env.vision import VISION_PROFILES, VisionProfile, VisionServer, vision_profile

POSES = np.array([[1.0, -0.5, 0.3], [-2.0, 1.0, 3.1]])


def _run(profile, ms=2000, seed=0, step=2):
    server = VisionServer(profile, 2, np.random.default_rng(seed))
    server.reset(0)
    got = []
    for now in range(0, ms, step):
        server.capture(now, POSES, (0.1, 0.2))
        got.extend((now, f) for f in server.poll(now))
    return server, got


def test_ssl_frames_arrive_about_35_ms_late_in_order_at_60_fps():
    server, got = _run("ssl")
    frames = [f for _, f in got]
    latencies = [now - f.capture_ms for now, f in got]
    assert 35 <= min(latencies) and max(latencies) <= 35 + 10 + 2  # + one 2 ms poll step
    captures = [f.capture_ms for f in frames]
    assert captures == sorted(captures)
    assert [f.arrival_ms for f in frames] == sorted(f.arrival_ms for f in frames)
    # 60 fps on a 2 ms grid: 119 or 120 frames in 2 s, minus drops and what is in flight.
    assert 110 <= len(frames) + server.frames_dropped <= 120


def test_lab_frames_are_up_to_a_second_late_but_never_older_than_999_ms():
    _, got = _run("lab", ms=5000)
    ages = [f.arrival_ms - f.capture_ms for _, f in got]
    assert min(ages) >= 500 and max(ages) <= 999
    assert np.mean(ages) > 600


def test_noise_matches_the_profile():
    _, got = _run("ssl", ms=20000)
    xs = np.array([f.robots[0][0] for _, f in got if f.robots[0] is not None])
    headings = np.array([f.robots[1][2] for _, f in got if f.robots[1] is not None])
    assert np.std(xs) == pytest.approx(0.0015, rel=0.15)
    assert np.mean(xs) == pytest.approx(1.0, abs=3e-4)
    # Heading noise wraps across ±π correctly (the robot faces 3.1 rad).
    err = np.remainder(headings - 3.1 + np.pi, 2 * np.pi) - np.pi
    assert np.std(err) == pytest.approx(math.radians(0.5), rel=0.15)
    assert (np.abs(headings) <= np.pi).all()


def test_drops_and_misses_happen_at_their_rates():
    profile = VisionProfile(frame_drop=0.2, detection_miss=0.3)
    server, got = _run(profile, ms=30000)
    total = len(got) + server.frames_dropped
    assert server.frames_dropped / total == pytest.approx(0.2, abs=0.03)
    missing = np.mean([f.robots[0] is None for _, f in got])
    assert missing == pytest.approx(0.3, abs=0.03)


def test_same_seed_same_frames_and_ideal_is_exact():
    assert _run("lab", seed=3)[1] == _run("lab", seed=3)[1]
    assert _run("lab", seed=3)[1] != _run("lab", seed=4)[1]
    _, got = _run("ideal", ms=100)
    assert all(f.robots[0] == (1.0, -0.5, 0.3) and f.capture_ms == now for now, f in got)


def test_profiles_and_bad_values():
    assert set(VISION_PROFILES) >= {"lab", "ssl"}
    with pytest.raises(ValueError, match="unknown vision profile 'foo'"):
        vision_profile("foo")
    with pytest.raises(ParameterError, match="VisionProfile.frame_drop"):
        VisionProfile(frame_drop=1.5)
