"""The robot's physical envelope comes from the plant, and no gains beat its bound."""

import dataclasses
import math

import pytest

from controllers import FirmwareConfig
from controllers.config import PidGains
from controllers.param_checks import override
from ubot_env.arena import Arena
from ubot_env.envelope import measure_envelope, move_bounds
from ubot_env.manufacturing import ManufacturingTolerances
from ubot_env.params import RobotParams
from ubot_env.section4 import SSL_ACCELERATION, SSL_TOP_SPEED, run_move

EXACT = dataclasses.replace(RobotParams(), tolerances=ManufacturingTolerances.none())


@pytest.fixture(scope="module")
def envelope():
    return measure_envelope(EXACT)


@pytest.fixture(scope="module")
def bounds():
    return move_bounds((0.5, 4.0), 0.05, EXACT)


def test_the_envelope_is_the_papers_robot(envelope):
    """About 2/3 of a leading SSL robot's top speed and 1/2 of its acceleration, from the
    motor curve, the battery and the bridge's current limit: no firmware is involved."""
    assert 0.60 <= envelope.top_speed / SSL_TOP_SPEED <= 0.73
    assert 0.45 <= envelope.peak_acceleration / SSL_ACCELERATION <= 0.55
    # Below the motors' free-run speed on this pack (forward: two wheels at cos 30°).
    free_rim = EXACT.motor.no_load_speed(EXACT.battery.voltage) * EXACT.wheel.radius
    assert envelope.top_speed < free_rim / math.cos(math.radians(30))
    # Braking is stronger: the gearbox's friction helps, and the back-EMF adds to the push.
    assert envelope.peak_deceleration > envelope.peak_acceleration
    assert envelope.acceleration_10_90 < envelope.peak_acceleration


def test_the_envelope_moves_with_the_physics_not_the_firmware(envelope):
    strong = measure_envelope(override(EXACT, **{"driver.current_limit": 1.5}))
    flat = measure_envelope(override(EXACT, **{"battery.voltage": 11.1}))
    assert strong.peak_acceleration > 1.3 * envelope.peak_acceleration
    assert flat.top_speed < 0.95 * envelope.top_speed


def test_the_move_bounds_are_consistent(envelope, bounds):
    short, long = bounds
    for b in bounds:
        assert b.reach_s < b.stop_s
        # Never faster than the envelope allows: accelerating at its peak to its top speed.
        a, v = envelope.peak_acceleration, envelope.top_speed
        d = b.distance - 0.05
        ideal = math.sqrt(2 * d / a) if d < v * v / (2 * a) else v / a + (d - v * v / (2 * a)) / v
        assert b.reach_s >= ideal
    assert long.reach_s > 4.0 / envelope.top_speed


def test_no_gains_beat_the_bound(bounds):
    """Firmware limits thrown wide open and gains turned far up, on a robot built exactly to
    the design with perfect vision: still no faster than the plant's own bound."""
    fw = FirmwareConfig()
    fw = dataclasses.replace(fw, limits=dataclasses.replace(
        fw.limits, max_wheel_speed=3.0, max_speed=5.0, max_acceleration=20.0,
        max_deceleration=20.0))
    fast = PidGains(kp=12.0, kd=0.3, tf=0.04, output_limit=20.0)
    fw = fw.with_gains(x=fast, y=fast, w1=PidGains(kp=2.0, ki=30.0, output_limit=1.0,
                                                   integrator_limit=1.0, kff=0.58))
    fw = fw.with_gains(w2=fw.gains.w1, w3=fw.gains.w1)
    arena = Arena([EXACT], vision="ideal", firmware=fw)
    for bound in bounds:
        trial = run_move(arena, bound.distance, 0.0, 0.0, seed=3)
        assert trial.reached_s is not None
        assert trial.reached_s >= bound.reach_s
