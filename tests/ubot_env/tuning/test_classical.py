"""Classical tuning: the plant fits recover known models, the rules give their textbook
numbers, and SIMC on a plant identified over the link gives a stable loop on the robot."""

import dataclasses
import math

import numpy as np
import pytest

from controllers.config import Gains
from teamserver.tuning_features import step_features
from teamserver.tuning_session import LinkTuningSession
from ubot_env.arena import Arena
from ubot_env.tuning.classical import (
    MIN_DEAD_TIME,
    PlantModel,
    closed_loop_poles,
    fit_plant,
    identify_position,
    identify_wheels,
    is_stable,
    pid_for,
)

T = np.arange(40) * 0.02  # s, 20 ms samples as the robot sends them


def test_fopdt_fit_recovers_a_known_plant():
    true = PlantModel(1.7, 0.13, 0.035)
    u = np.full(len(T), 0.4)
    noise = np.random.default_rng(0).normal(0.0, 0.005, len(T))
    fit = fit_plant(T, u, true.simulate(T, u) + noise)
    assert fit.gain == pytest.approx(1.7, rel=0.05)
    assert fit.time_constant == pytest.approx(0.13, rel=0.15)
    assert fit.dead_time == pytest.approx(0.035, abs=0.01)


def test_integrating_fit_recovers_a_known_plant():
    true = PlantModel(0.8, 0.06, 0.08, integrating=True)
    u = 0.6 * np.exp(-T / 0.3)  # a decaying velocity command, as a P loop gives
    fit = fit_plant(T, u, true.simulate(T, u), integrating=True)
    assert fit.integrating and fit.gain == pytest.approx(0.8, rel=0.05)
    assert fit.time_constant + fit.dead_time == pytest.approx(0.14, rel=0.15)


def test_the_fitted_delay_is_at_least_the_sampling():
    fit = fit_plant(T, np.ones(len(T)), 1.0 - np.exp(-T / 0.1))  # no delay at all
    assert fit.dead_time >= MIN_DEAD_TIME


def test_rules_give_their_textbook_gains():
    base = Gains().w1
    plant = PlantModel(2.0, 0.1, 0.02)
    theta = 0.02 + 0.01  # the fitted delay plus half a sample for the digital hold
    simc = pid_for(plant, "simc", base)
    assert simc.kp == pytest.approx(0.1 / (2.0 * 2 * theta))
    assert simc.ki == pytest.approx(simc.kp / min(0.1, 8 * theta))
    assert simc.kff == pytest.approx(0.5) and simc.kd == 0.0
    zn = pid_for(plant, "zn", base)
    assert zn.kp == pytest.approx(0.9 * 0.1 / (2.0 * theta))
    assert zn.ki == pytest.approx(zn.kp / (3.33 * theta))
    integrating = PlantModel(0.8, 0.06, 0.08, integrating=True)
    simc = pid_for(integrating, "simc", Gains().x)
    theta = 0.08 + 0.03 + 0.01  # half rule: half the lag joins the delay
    assert simc.kp == pytest.approx(1 / (0.8 * 2 * theta))
    assert simc.ki == pytest.approx(simc.kp / (8 * theta))
    assert simc.tf == Gains().x.tf and simc.output_limit == Gains().x.output_limit
    with pytest.raises(ValueError, match="rule"):
        pid_for(plant, "cohen-coon", base)


def test_simc_on_the_model_is_stable_and_greed_is_not():
    plant = PlantModel(1.7, 0.13, 0.03)
    gains = pid_for(plant, "simc", Gains().w1)
    assert is_stable(plant, gains)
    assert not is_stable(plant, dataclasses.replace(gains, kp=20 * gains.kp))
    assert np.all(np.isfinite(closed_loop_poles(plant, gains)))


@pytest.fixture
def session():
    arena = Arena(1, vision="ssl")
    arena.reset(seed=2, poses=[(0.0, 0.0, 0.0)], ball=(0.0, 2.0))
    session = LinkTuningSession.for_arena(arena)
    session.hold(1000)
    yield session
    session.close()


def test_simc_wheel_gains_from_a_bump_test_give_a_stable_loop(session):
    plant = identify_wheels(session, ["w1"])["w1"]
    assert 1.4 < plant.gain < 2.0  # m/s per duty: the 1.72 m/s no-load speed, loaded
    assert 0.05 < plant.time_constant < 0.3
    gains = pid_for(plant, "simc", Gains().w1)
    assert is_stable(plant, gains)
    session.set_gains("w1", gains)
    for amplitude in (0.5, 1.0):  # on the robot, over the link: it settles, no limit cycle
        t, setpoint, speed, duty = session.step_test("w1", amplitude, 1.2).columns()
        f = step_features(t, setpoint, speed, duty, 1.0)
        # The first samples overshoot (the motor side spins through the gearbox backlash
        # before the wheel takes the load; the bridge's current limit holds the push back,
        # which the linear model behind SIMC does not know), then the loop settles.
        assert f.settling_time < 0.9 and f.steady_state_error < 0.05
        assert np.std(speed[-10:]) < 0.05 * amplitude
        session.hold(400)


def test_simc_heading_gains_give_a_stable_loop(session):
    plant = identify_position(session, ["th"])["th"]
    assert plant.integrating and 0.5 < plant.gain < 1.2
    gains = pid_for(plant, "simc", Gains().th)
    assert is_stable(plant, gains)
    session.set_gains("th", gains)
    t, setpoint, heading, spin = session.step_test("th", math.pi / 2, 1.5).columns()
    f = step_features(t, setpoint, heading, spin, 5.0)
    assert f.overshoot < 0.2 and f.steady_state_error < 0.05
