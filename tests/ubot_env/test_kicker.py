"""The kicker model: paper Sec. 4's speeds come out of the physics, and the physics adds up."""

import math
from dataclasses import replace

import numpy as np
import pytest

from controllers.param_checks import ParameterError
from ubot_env.kicker import (
    KICKER_DRIVERS,
    PACK_RESISTANCE,
    PACK_VOLTAGE,
    KickerDriver,
    SolenoidParams,
    calibrate_solenoid,
    simulate_kick,
    speed_table,
)

SOLENOID = SolenoidParams()
ENHANCED = KICKER_DRIVERS["enhanced"]
DRIVER_2015 = KICKER_DRIVERS["2015"]


def test_enhanced_driver_kicks_at_the_papers_2_8_m_s():
    assert simulate_kick(SOLENOID, ENHANCED, 9).ball_speed == pytest.approx(2.8, rel=0.02)


def test_2015_driver_kicks_near_1_4_m_s_from_its_own_hardware():
    # Not calibrated: the same solenoid, switched by a Darlington straight off the robot's
    # charged 3S pack.
    assert DRIVER_2015.supply == "battery"
    assert simulate_kick(SOLENOID, DRIVER_2015, 9).ball_speed == pytest.approx(1.4, rel=0.1)


def test_the_default_pack_is_the_plants():
    from ubot_env.params import BatteryParams

    assert (PACK_VOLTAGE, PACK_RESISTANCE) == (BatteryParams().voltage,
                                               BatteryParams().internal_resistance)


@pytest.mark.parametrize("driver", [ENHANCED, DRIVER_2015], ids=lambda d: d.name)
def test_speed_rises_strictly_with_level_and_saturates(driver):
    speeds = speed_table(SOLENOID, driver)
    assert len(speeds) == 10
    assert speeds[0] == 0.0
    steps = np.diff(speeds)
    assert (steps > 0).all()
    assert steps[8] < steps[1] / 5  # 8→9 adds far less than 1→2
    # From level 2 on each step is smaller than the last (the first two are alike: in the
    # shortest pulses the current is still rising, so the curve starts slightly convex).
    assert (np.diff(steps[1:]) < 0).all()


@pytest.mark.parametrize("driver", [ENHANCED, DRIVER_2015], ids=lambda d: d.name)
@pytest.mark.parametrize("level", range(1, 10))
def test_ball_energy_is_a_small_part_of_the_energy_drawn(driver, level):
    kick = simulate_kick(SOLENOID, driver, level)
    assert kick.ball_energy == pytest.approx(0.5 * 0.046 * kick.ball_speed**2)
    assert 0 < kick.ball_energy <= kick.energy_in
    # Solenoid kickers turn a few percent of their electrical energy into ball energy: most
    # goes into the coil's resistance, the plunger's own motion and the flyback diode.
    assert 0.005 < kick.efficiency < 0.20
    if driver.supply == "capacitor":
        assert kick.energy_in < driver.stored_energy


def _trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    """∫ y dt by the trapezoid rule (numpy's ``trapezoid`` is numpy 2 only; the project
    supports numpy 1.26)."""
    return float(np.sum((y[1:] + y[:-1]) * np.diff(t)) / 2.0)


@pytest.mark.parametrize("driver", [ENHANCED, DRIVER_2015], ids=lambda d: d.name)
def test_energy_drawn_balances_losses_and_stored_energy_up_to_the_stroke_end(driver):
    # Source energy = ∫ i²R dt + ½ L i² + ½ (m_p + m_b) v² + ½ k x² + F_f x while the ball rides
    # the plate: the back-EMF term and the co-energy force must agree for this to close.
    kick = simulate_kick(SOLENOID, driver, 9, trace=True)
    tr = kick.trace
    assert kick.time_to_stroke is not None
    n = int(np.argmax(tr.t >= kick.time_to_stroke))  # samples before the end stop
    t, i, x, v, vs = (a[:n] for a in (tr.t, tr.current, tr.position, tr.velocity,
                                      tr.source_voltage))
    if driver.supply == "capacitor":
        r_total = SOLENOID.coil_resistance + driver.switch_resistance + driver.capacitor_esr
        drawn = 0.5 * driver.capacitance * (vs[0] ** 2 - vs[-1] ** 2)
    else:
        r_total = SOLENOID.coil_resistance + driver.switch_resistance + PACK_RESISTANCE
        drawn = PACK_VOLTAGE * _trapezoid(i, t)
    inductance = SOLENOID.inductance_out + SOLENOID.inductance_gradient * x[-1]
    # The switch's saturation voltage (a Darlington's) takes V·i too.
    held = (_trapezoid(i * i * r_total + driver.switch_drop * i, t)
            + 0.5 * inductance * i[-1] ** 2
            + 0.5 * (SOLENOID.plunger_mass + 0.046) * v[-1] ** 2
            + 0.5 * SOLENOID.spring_stiffness * x[-1] ** 2 + SOLENOID.friction_force * x[-1])
    assert held == pytest.approx(drawn, rel=0.01)


def test_a_lower_battery_gives_a_slower_2015_kick():
    full = simulate_kick(SOLENOID, DRIVER_2015, 9).ball_speed
    low = simulate_kick(SOLENOID, DRIVER_2015, 9, battery_voltage=10.0).ball_speed
    tired = simulate_kick(SOLENOID, DRIVER_2015, 9, battery_resistance=0.5).ball_speed
    assert low < full and tired < full


def test_a_lower_capacitor_voltage_gives_a_slower_enhanced_kick():
    low = replace(ENHANCED, charge_voltage=25.0)
    assert simulate_kick(SOLENOID, low, 9).ball_speed < simulate_kick(SOLENOID, ENHANCED,
                                                                      9).ball_speed
    # The battery's values do not reach a capacitor driver.
    assert simulate_kick(SOLENOID, ENHANCED, 9, battery_voltage=9.0) == simulate_kick(
        SOLENOID, ENHANCED, 9)


def test_recharge_time_follows_from_the_charger():
    d = ENHANCED
    expected = 0.5 * d.capacitance * d.charge_voltage**2 / (d.charger_power
                                                           * d.charger_efficiency)
    assert d.recharge_time == pytest.approx(expected)
    assert d.refire_interval == pytest.approx(max(expected, d.min_refire))
    assert DRIVER_2015.recharge_time == 0.0
    assert DRIVER_2015.refire_interval == DRIVER_2015.min_refire > 0


def test_level_zero_is_no_kick():
    kick = simulate_kick(SOLENOID, ENHANCED, 0)
    assert (kick.ball_speed, kick.pulse, kick.energy_in, kick.efficiency) == (0, 0, 0, 0)
    assert kick.time_to_stroke is None


def test_pulse_is_proportional_to_level():
    for level in (1, 5, 9):
        kick = simulate_kick(SOLENOID, ENHANCED, level)
        assert kick.pulse == pytest.approx(level / 9 * ENHANCED.max_pulse)


def test_a_short_kick_releases_the_ball_mid_stroke_at_the_peak_joint_speed():
    kick = simulate_kick(SOLENOID, ENHANCED, 3, trace=True)
    tr = kick.trace
    assert kick.time_to_stroke is None
    assert tr.position[-1] < SOLENOID.stroke
    assert kick.ball_speed == pytest.approx(tr.velocity.max())
    assert kick.ball_speed > tr.velocity[-1]  # the plate slows, the ball goes on


def test_a_full_kick_releases_the_ball_at_the_end_stop():
    kick = simulate_kick(SOLENOID, ENHANCED, 9, trace=True)
    assert 0 < kick.time_to_stroke <= kick.pulse + 1e-9
    assert kick.trace.position.max() == SOLENOID.stroke


def test_trace_is_physical():
    tr = simulate_kick(SOLENOID, ENHANCED, 9, trace=True).trace
    assert (np.diff(tr.t) > 0).all()
    assert (tr.current >= 0).all()
    assert ((tr.position >= 0) & (tr.position <= SOLENOID.stroke)).all()
    assert tr.source_voltage[0] == ENHANCED.charge_voltage
    assert (np.diff(tr.source_voltage) <= 0).all()


def test_a_stiff_spring_stalls_the_plunger_and_friction_can_hold_it():
    stiff = replace(SOLENOID, spring_stiffness=1000.0)
    kick = simulate_kick(stiff, replace(DRIVER_2015, max_pulse=0.06), 9)
    assert kick.time_to_stroke is None and 0 < kick.ball_speed < 1.4
    stuck = simulate_kick(replace(SOLENOID, friction_force=50.0), DRIVER_2015, 9)
    assert stuck.ball_speed == 0.0 and stuck.energy_in > 0 and stuck.efficiency == 0.0


def test_calibration_reproduces_the_shipped_solenoid():
    calibrated = calibrate_solenoid()
    assert calibrated.inductance_in == pytest.approx(SOLENOID.inductance_in, abs=0.05e-3)
    assert simulate_kick(calibrated, ENHANCED, 9).ball_speed == pytest.approx(2.8, abs=1e-4)
    assert replace(calibrated, inductance_in=SOLENOID.inductance_in) == SOLENOID


def test_calibration_says_when_the_target_is_out_of_reach():
    with pytest.raises(ParameterError, match="not reachable"):
        calibrate_solenoid(target_speed=10.0)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: SolenoidParams(stroke=0.0), "stroke"),
        (lambda: SolenoidParams(coil_resistance=-1.0), "coil_resistance"),
        (lambda: SolenoidParams(inductance_in=0.002), "inductance_in"),
        (lambda: SolenoidParams(friction_force=math.nan), "friction_force"),
        (lambda: SolenoidParams(plunger_mass=0.0), "plunger_mass"),
        (lambda: replace(ENHANCED, supply="supercap"), "supply"),
        (lambda: replace(ENHANCED, charge_voltage=50.0), "charge_voltage"),
        (lambda: replace(ENHANCED, capacitance=0.0), "capacitance"),
        (lambda: replace(ENHANCED, charger_efficiency=1.5), "charger_efficiency"),
        (lambda: replace(ENHANCED, max_pulse=0.0), "max_pulse"),
        (lambda: replace(DRIVER_2015, switch_resistance=-0.1), "switch_resistance"),
        (lambda: KickerDriver(name="", supply="battery", max_pulse=0.01), "name"),
        (lambda: simulate_kick(SOLENOID, ENHANCED, 10), "level"),
        (lambda: simulate_kick(SOLENOID, ENHANCED, 1.5), "level"),
        (lambda: simulate_kick(SOLENOID, ENHANCED, 1, levels=0), "levels"),
        (lambda: simulate_kick(SOLENOID, ENHANCED, 1, ball_mass=0.0), "ball_mass"),
        (lambda: simulate_kick(SOLENOID, DRIVER_2015, 1, battery_voltage=-1.0),
         "battery_voltage"),
        (lambda: simulate_kick(SOLENOID, DRIVER_2015, 1, battery_resistance=math.inf),
         "battery_resistance"),
    ],
)
def test_bad_parameters_fail_naming_the_field(make, field):
    with pytest.raises(ParameterError, match=rf"\b{field}\b"):
        make()
