"""Hard acceleration slips (traction limit), gentle acceleration does not; backlash."""

import math

import numpy as np

from ubot_env.config import override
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


def test_full_duty_from_rest_slips_and_fools_the_encoders(world1):
    slip, odo_err = _forward_run(world1, lambda t: 1.0, 40)
    assert slip > 0.3  # m/s between rim and carpet: the wheels spin up faster than the robot
    # The encoders report travel the robot never made: several % of the distance.
    assert odo_err > 0.03 * world1.robot_pose(0)[0]


def test_gentle_ramp_rolls_without_slip(world1):
    slip, odo_err = _forward_run(world1, lambda t: min(0.6, 0.006 * t), 150)
    assert slip < 0.03
    # What is left is tyre creep under the rollers' drag: under 1 % of the distance.
    assert abs(odo_err) < 0.01 * world1.robot_pose(0)[0]


def test_traction_limit_scales_with_friction():
    grippy = override(RobotParams(), **{"wheel.traction_friction": 2.0})
    results = []
    for rp in (RobotParams(), grippy):
        w = World(robots=[rp])
        w.set_robot_pose(0, 0.0, 0.0, 0.0)
        w.set_duties(0, 1.0, -1.0, 0.0)
        w.step(5)  # 10 ms
        results.append(w.robot_velocity(0)[0])
    assert results[1] > 1.5 * results[0]  # more friction, more acceleration before it slips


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
