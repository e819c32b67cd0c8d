"""The drive's physics: the bridge's current limit, traction and slip, battery sag, dry
friction, the centre of mass, backlash."""

import math

import numpy as np
import pytest

from controllers.param_checks import override
from ubot_env.manufacturing import RobotBuild
from ubot_env.params import RobotParams
from ubot_env.world import World


def _forward_run(world, duty_of_tick, ticks):
    """Drive forward (wheels 1 and 2 opposite); return max slip and final odometry error."""
    slip = 0.0
    for t in range(ticks):
        d = duty_of_tick(t)
        world.set_duties(0, d, -d, 0.0)
        world.step()
        s = world.state()
        theta = s.robot_poses[0, 2]
        # Ground speed of wheel 1's contact along its drive direction (−60° wheel).
        phi = theta - math.pi / 3
        v_contact = -math.sin(phi) * s.robot_velocities[0, 0] + math.cos(phi) * \
            s.robot_velocities[0, 1] + s.robot_velocities[0, 2] * world.robot_params[0].wheel_base
        slip = max(slip, abs(s.motor_speeds[0, 0] - v_contact))
    rp = world.robot_params[0]
    rim = 2 * math.pi * rp.wheel.radius / rp.motor.counts_per_wheel_rev
    e = world.encoder_counts(0)
    odometry_forward = (e[0] - e[1]) * rim / math.sqrt(3)
    return slip, odometry_forward - world.robot_pose(0)[0]


def _strong(robot=None, amps=4.0):
    """The robot on a bridge whose current limit sits far above the traction limit."""
    return override(robot if robot is not None else RobotParams(),
                    **{"driver.current_limit": amps})


def test_full_duty_from_rest_rolls_at_the_current_limit(world1):
    """The default bridge holds the current at its limit: the wheels push under their grip,
    creep but do not skid, and the robot accelerates at the drive's own rate."""
    slip, odo_err = _forward_run(world1, lambda t: 1.0, 25)
    s = world1.state()
    assert np.abs(s.motor_currents[0]).max() <= world1.robot_params[0].driver.current_limit
    assert slip < 0.05  # m/s: creep under the push, no skid
    x = world1.robot_pose(0)[0]
    # The encoders overcount by the tyres' creep (a few per cent at this push): the
    # paper's "slight wheel slip during hard accelerations".
    assert 0.005 * x < odo_err < 0.05 * x
    # 0.5 s at full duty: between 1.6 and 2.1 m/s² on average (half the SSL robots' rate).
    assert 0.5 * 1.6 * 0.5**2 < x < 0.5 * 2.1 * 0.5**2


def test_a_bridge_stronger_than_the_grip_skids_and_fools_the_encoders():
    world = World(robots=[_strong()])
    world.set_robot_pose(0, 0.0, 0.0, 0.0)
    world.set_ball(0.0, 1.5)
    slip, odo_err = _forward_run(world, lambda t: 1.0, 40)
    assert slip > 0.3  # m/s between rim and carpet: the wheels spin up faster than the robot
    # The encoders report travel the robot never made: several % of the distance.
    assert odo_err > 0.03 * world.robot_pose(0)[0]


def test_gentle_ramp_rolls_without_slip(world1):
    slip, odo_err = _forward_run(world1, lambda t: min(0.6, 0.006 * t), 150)
    assert slip < 0.03
    # What is left is tyre creep under the rollers' drag: under 1 % of the distance.
    assert abs(odo_err) < 0.01 * world1.robot_pose(0)[0]


def test_traction_limit_scales_with_friction():
    grippy = override(_strong(), **{"wheel.traction_friction": 2.0})
    results = []
    for rp in (_strong(), grippy):
        w = World(robots=[rp])
        w.set_robot_pose(0, 0.0, 0.0, 0.0)
        w.set_duties(0, 1.0, -1.0, 0.0)
        w.step(10)  # 20 ms
        results.append(w.robot_velocity(0)[0])
    assert results[1] > 1.5 * results[0]  # more friction, more acceleration before it slips


def test_the_battery_sags_under_a_hard_start_and_a_weak_pack_is_slower():
    fresh = World(robots=1)
    fresh.set_robot_pose(0, -2.0, 0.0, 0.0)
    fresh.set_duties(0, 1.0, -1.0, 1.0)
    fresh.step(5)
    s = fresh.state()
    battery = fresh.robot_params[0].battery
    supply = np.abs(s.motor_currents[0]).sum()  # duty 1: the pack supplies the motors' current
    assert s.bus_voltages[0] == pytest.approx(
        battery.voltage - battery.internal_resistance * (supply + battery.electronics_current),
        abs=0.05)
    speeds = []
    for ohms in (0.1, 2.0):
        w = World(robots=[override(RobotParams(), **{"battery.internal_resistance": ohms})])
        w.set_robot_pose(0, -2.0, 0.0, 0.0)
        w.set_duties(0, 1.0, -1.0, 0.0)
        w.step(1000)
        speeds.append(w.robot_velocity(0)[0])
    assert speeds[1] < 0.97 * speeds[0]


def test_dry_friction_holds_a_lightly_driven_wheel_at_rest():
    w = World(robots=1)
    w.set_robot_pose(0, 0.0, 0.0, 0.0)
    w.set_duties(0, 0.01, 0.0, 0.0)  # 0.12 V: under the gearmotor's breakaway torque
    w.step(100)
    assert w.state().motor_speeds[0, 0] == 0.0 and w.encoder_counts(0)[0] == 0
    w.set_duties(0, 0.2, 0.0, 0.0)
    w.step(100)
    assert w.state().motor_speeds[0, 0] > 0.05 and w.encoder_counts(0)[0] > 0


def test_an_off_centre_mass_unloads_a_wheel_and_that_one_skids_first():
    """Centre of mass toward wheel 3 (the rear): wheels 1 and 2 carry less, and on a strong
    bridge they reach their grip sooner."""
    loaded = override(_strong(), build=RobotBuild(com_offset=(-0.02, 0.0)))
    loads = loaded.wheel_normal_loads()
    assert loads[0] < loaded.wheel_normal_load < loads[2]
    skids = []
    for rp in (_strong(), loaded):
        w = World(robots=[rp])
        w.set_robot_pose(0, 0.0, 0.0, 0.0)
        skids.append(_forward_run(w, lambda t: 0.3, 20)[0])  # just under the centred grip
    assert skids[0] < 0.02 < 2 * skids[0] < skids[1]


def test_backlash_costs_encoder_travel_at_each_reversal():
    """Rocking back and forth at low acceleration: encoder error grows with the backlash."""
    errors = []
    for backlash_deg in (0.0, 3.0):
        rp = override(RobotParams(), **{"motor.backlash": math.radians(backlash_deg)})
        w = World(robots=[rp])
        w.set_robot_pose(0, 0.0, 0.0, 0.0)
        truth = 0.0
        enc_total = 0.0
        last = w.encoder_counts(0)
        last_x = 0.0
        rim = 2 * math.pi * rp.wheel.radius / rp.motor.counts_per_wheel_rev
        for t in range(400):
            d = 0.25 * math.sin(2 * math.pi * t / 50)  # 1 Hz rocking, ±0.46 m/s
            w.set_duties(0, d, -d, 0.0)
            w.step()
            e = w.encoder_counts(0)
            enc_total += abs((e[0] - last[0]) - (e[1] - last[1])) * rim / math.sqrt(3)
            x = w.robot_pose(0)[0]
            truth += abs(x - last_x)
            last, last_x = e, x
        errors.append(enc_total - truth)
    assert abs(errors[0]) < 0.01
    # Eight periods over 8 s; each slow-down lets the motor side fall back through the
    # band, r·backlash ≈ 1.5 mm at 3° on each wheel, which the encoders never see.
    assert abs(errors[1]) > abs(errors[0]) + 0.005
    assert np.isfinite(errors).all()
