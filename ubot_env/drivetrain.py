"""The per-substep plant kernel: twelve motor–gearbox–wheel drives, dribblers and the ball.

One compiled call per physics substep computes, for every robot, the three
wheels' traction forces and the dribbler's grip, and for the ball its rolling
resistance, and writes them as body forces for pymunk to integrate. pymunk
does the rigid bodies and the contacts; this kernel does what pymunk has no
notion of.

Each wheel drive, from the H-bridge to the carpet:

* **Motor**: armature ``V·u = i·R + Ke·N·ω_m`` (brake-mode H-bridge, so duty 0
  shorts the motor), current clipped by the driver's limit, torque at the
  output ``η·N·Kt·i`` minus viscous friction. Integrated implicitly, so the
  stiff back-EMF damping is stable at any substep.
* **Backlash**: the motor side (rotor inertia reflected through the gearbox)
  and the wheel side are two inertias joined by a dead band of ``backlash``
  radians. Inside the band they move freely; at its edge, while the motor
  pushes into it, they move as one (a plastic impact on engagement). The
  encoder sits on the motor shaft, so every reversal reads up to one band of
  travel the wheel never made — one source of the paper's dead-reckoning drift.
* **Contact**: the rim's speed ``r·ω_w`` against the ground speed of the
  contact point along the drive direction gives a creep force
  ``c·(r·ω_w − v_c)``, clipped to the traction limit ``μ·m·g/3``: hard
  acceleration slips — the other source of drift. The rollers across the wheel
  roll freely, with a little bearing drag.

Sign conventions follow the brief's Eq. 1/2: wheel ``k`` sits at ``α_k`` in the
robot frame and drives along ``d_k = (−sin α_k, cos α_k)``, so positive speed
turns the robot counter-clockwise.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from ubot_env.params import GRAVITY, WHEEL_ANGLES, BallParams, RobotParams

# Columns of the per-wheel constants, shape (robots, 3, N_WHEEL_CONSTANTS).
J_MOTOR = 0  # kg·m²; rotor inertia reflected to the output shaft
J_WHEEL = 1  # kg·m²; wheel inertia
TORQUE_PER_DUTY = 2  # N·m; η·N·Kt·V/R, output torque per unit duty at standstill
EMF_DAMPING = 3  # N·m·s/rad; η·N²·Kt·Ke/R, back-EMF damping at the output shaft
VISCOUS = 4  # N·m·s/rad; gearbox and bearing friction at the output shaft
TORQUE_LIMIT = 5  # N·m; η·N·Kt·i_max
V_OVER_R = 6  # A per unit duty; V/R
KEN_OVER_R = 7  # A·s/rad; Ke·N/R
CURRENT_LIMIT = 8  # A
RADIUS = 9  # m
SLIP_DAMPING = 10  # N/(m/s)
TRACTION_LIMIT = 11  # N; μ times the wheel's normal load
ROLLER_DAMPING = 12  # N/(m/s)
HALF_BACKLASH = 13  # rad
COUNTS_PER_RAD = 14  # encoder counts per output-shaft radian
MOUNT_ANGLE = 15  # rad; α_k in the robot frame
MOUNT_RADIUS = 16  # m; R, centre to contact
N_WHEEL_CONSTANTS = 17

# Columns of the per-robot constants, shape (robots, N_ROBOT_CONSTANTS).
FRONT_OFFSET = 0  # m
MOUTH_HALF_WIDTH = 1  # m
SENSOR_RANGE = 2  # m
CAPTURE_GAP = 3  # m
GRIP_FORCE = 4  # N at full dribbler duty
GRIP_STIFFNESS = 5  # N/m
GRIP_DAMPING = 6  # N·s/m
N_ROBOT_CONSTANTS = 7

# Columns of the ball constants.
BALL_MASS = 0
BALL_INERTIA = 1
BALL_DECELERATION = 2
BALL_SPIN_DECAY = 3
BALL_RADIUS = 4
N_BALL_CONSTANTS = 5

# Columns of the per-wheel state, shape (robots, 3, N_WHEEL_STATE).
OMEGA_MOTOR = 0  # rad/s, motor side at the output shaft
OMEGA_WHEEL = 1  # rad/s
GAP = 2  # rad; backlash position, + when the motor side leads
ANGLE_MOTOR = 3  # rad; motor side at the output shaft: what the encoder counts
N_WHEEL_STATE = 4


def wheel_constants(robot: RobotParams) -> np.ndarray:
    """The kernel's per-wheel constants for one robot, shape (3, N_WHEEL_CONSTANTS)."""
    m, w = robot.motor, robot.wheel
    n, eta = m.gear_ratio, m.gear_efficiency
    row = np.zeros(N_WHEEL_CONSTANTS)
    row[J_MOTOR] = m.rotor_inertia * n * n
    row[J_WHEEL] = w.inertia
    row[TORQUE_PER_DUTY] = eta * n * m.kt * m.battery_voltage / m.resistance
    row[EMF_DAMPING] = eta * n * n * m.kt * m.ke / m.resistance
    row[VISCOUS] = m.viscous_friction * n * n
    row[TORQUE_LIMIT] = eta * n * m.kt * m.current_limit
    row[V_OVER_R] = m.battery_voltage / m.resistance
    row[KEN_OVER_R] = m.ke * n / m.resistance
    row[CURRENT_LIMIT] = m.current_limit
    row[RADIUS] = w.radius
    row[SLIP_DAMPING] = w.slip_damping
    row[TRACTION_LIMIT] = w.traction_friction * robot.mass * GRAVITY / 3.0
    row[ROLLER_DAMPING] = w.roller_damping
    row[HALF_BACKLASH] = m.backlash / 2.0
    row[COUNTS_PER_RAD] = m.counts_per_wheel_rev / (2.0 * math.pi)
    row[MOUNT_RADIUS] = robot.wheel_base
    out = np.tile(row, (3, 1))
    out[:, MOUNT_ANGLE] = WHEEL_ANGLES
    return out


def robot_constants(robot: RobotParams) -> np.ndarray:
    """The kernel's per-robot constants, shape (N_ROBOT_CONSTANTS,)."""
    out = np.zeros(N_ROBOT_CONSTANTS)
    out[FRONT_OFFSET] = robot.front_offset
    out[MOUTH_HALF_WIDTH] = robot.mouth_width / 2.0
    out[SENSOR_RANGE] = robot.ball_sensor_range
    out[CAPTURE_GAP] = robot.dribbler.capture_gap
    out[GRIP_FORCE] = robot.dribbler.grip_force
    out[GRIP_STIFFNESS] = robot.dribbler.stiffness
    out[GRIP_DAMPING] = robot.dribbler.damping
    return out


def ball_constants(ball: BallParams) -> np.ndarray:
    out = np.zeros(N_BALL_CONSTANTS)
    out[BALL_MASS] = ball.mass
    out[BALL_INERTIA] = ball.inertia
    out[BALL_DECELERATION] = ball.rolling_deceleration
    out[BALL_SPIN_DECAY] = ball.spin_decay_time
    out[BALL_RADIUS] = ball.radius
    return out


@njit(cache=True, inline="always")
def _motor_torque_terms(c, duty, omega):
    """Output torque as ``a − b·ω'`` for the implicit update, within the current limit."""
    current = c[V_OVER_R] * duty - c[KEN_OVER_R] * omega
    if current > c[CURRENT_LIMIT]:
        return c[TORQUE_LIMIT], 0.0
    if current < -c[CURRENT_LIMIT]:
        return -c[TORQUE_LIMIT], 0.0
    return c[TORQUE_PER_DUTY] * duty, c[EMF_DAMPING]


@njit(cache=True, inline="always")
def _clip(x, limit):
    return min(max(x, -limit), limit)


@njit(cache=True)
def _wheel_step(c, s, duty, v_contact, dt):
    """Advance one drive by ``dt`` given the contact's ground speed; return the traction force."""
    r = c[RADIUS]
    k = c[SLIP_DAMPING]
    f_max = c[TRACTION_LIMIT]
    jm = c[J_MOTOR]
    jw = c[J_WHEEL]
    om = s[OMEGA_MOTOR]
    ow = s[OMEGA_WHEEL]
    gap = s[GAP]
    half = c[HALF_BACKLASH]
    a, b = _motor_torque_terms(c, duty, om)
    b += c[VISCOUS]

    # Each side alone (implicit in its own damping), to decide engagement.
    om_free = (jm * om + dt * a) / (jm + dt * b)
    ow_free = (jw * ow + dt * r * k * v_contact) / (jw + dt * r * r * k)
    engaged = half <= 0.0 or (gap >= half and om_free >= ow_free) or (
        gap <= -half and om_free <= ow_free
    )
    if engaged:
        j = jm + jw
        omega = (j * om + dt * (a + r * k * v_contact)) / (j + dt * (b + r * r * k))
        force = k * (r * omega - v_contact)
        if abs(force) > f_max:
            force = _clip(force, f_max)
            omega = (j * om + dt * (a - r * force)) / (j + dt * b)
        s[OMEGA_MOTOR] = omega
        s[OMEGA_WHEEL] = omega
    else:
        force = k * (r * ow_free - v_contact)
        if abs(force) > f_max:
            force = _clip(force, f_max)
            ow_free = ow - dt * r * force / jw
        gap += dt * (om_free - ow_free)
        if gap > half or gap < -half:
            gap = _clip(gap, half)
            shared = (jm * om_free + jw * ow_free) / (jm + jw)  # plastic impact
            om_free = shared
            ow_free = shared
        s[OMEGA_MOTOR] = om_free
        s[OMEGA_WHEEL] = ow_free
        s[GAP] = gap
    s[ANGLE_MOTOR] += dt * s[OMEGA_MOTOR]
    return force


@njit(cache=True)
def ball_splits(bodies, ball, cv, dt, max_travel):
    """How many pieces a substep needs so the ball moves at most ``max_travel`` in each.

    pymunk finds contacts only once shapes overlap, so a fast ball would sink
    up to one substep's travel into a wall or a robot before bouncing.
    """
    travel = math.hypot(bodies[ball, cv], bodies[ball, cv + 1]) * dt
    if travel <= max_travel:
        return 1
    return int(math.ceil(travel / max_travel))


@njit(cache=True)
def mouth_coordinates(x, y, theta, bx, by, front_offset, ball_radius):
    """The ball in the robot frame: (gap from the face to the ball's surface, lateral offset)."""
    dx = bx - x
    dy = by - y
    ct = math.cos(theta)
    st = math.sin(theta)
    forward = ct * dx + st * dy
    lateral = -st * dx + ct * dy
    return forward - front_offset - ball_radius, lateral


@njit(cache=True)
def plant_substep(
    bodies, layout, n_robots, duties, dribbler, wheel_c, robot_c, ball_c, wheel_s,
    forces, encoders, dt,
):
    """Compute every robot's and the ball's body force for the next ``dt`` substep.

    ``bodies`` is pymunk's batch record array (robots in rows ``0..n−1``, the
    ball in row ``n``) and ``layout`` the columns of angle, position,
    velocity and angular velocity in it. Writes ``forces`` (fx, fy, torque per
    dynamic body) and ``encoders`` (integer counts).
    """
    ca, cp, cv, cw = layout[0], layout[1], layout[2], layout[3]
    ball = n_robots
    bx = bodies[ball, cp]
    by = bodies[ball, cp + 1]
    bvx = bodies[ball, cv]
    bvy = bodies[ball, cv + 1]
    ball_r = ball_c[BALL_RADIUS]
    ball_fx = 0.0
    ball_fy = 0.0
    for i in range(n_robots):
        theta = bodies[i, ca]
        x = bodies[i, cp]
        y = bodies[i, cp + 1]
        vx = bodies[i, cv]
        vy = bodies[i, cv + 1]
        w = bodies[i, cw]
        fx = 0.0
        fy = 0.0
        torque = 0.0
        for k in range(3):
            c = wheel_c[i, k]
            phi = theta + c[MOUNT_ANGLE]
            ex = math.cos(phi)
            ey = math.sin(phi)
            # Drive direction d = (−sin φ, cos φ); the contact moves at v + ω·R·d.
            v_contact = -ey * vx + ex * vy + w * c[MOUNT_RADIUS]
            duty = min(max(duties[i, k], -1.0), 1.0)
            traction = _wheel_step(c, wheel_s[i, k], duty, v_contact, dt)
            lateral = -c[ROLLER_DAMPING] * (ex * vx + ey * vy)
            fx += -ey * traction + ex * lateral
            fy += ex * traction + ey * lateral
            torque += c[MOUNT_RADIUS] * traction
            encoders[i, k] = math.floor(wheel_s[i, k, ANGLE_MOTOR] * c[COUNTS_PER_RAD])

        rc = robot_c[i]
        gap, lateral_off = mouth_coordinates(x, y, theta, bx, by, rc[FRONT_OFFSET], ball_r)
        in_mouth = abs(lateral_off) <= rc[MOUTH_HALF_WIDTH] and gap >= -ball_r
        grip = rc[GRIP_FORCE] * min(max(dribbler[i], 0.0), 1.0)
        if grip > 0.0 and in_mouth and gap <= rc[CAPTURE_GAP]:
            # Pull the ball to the roller's centre, slightly pressed into the face.
            ct = math.cos(theta)
            st = math.sin(theta)
            reach = rc[FRONT_OFFSET] + ball_r - 0.002
            tx = x + ct * reach
            ty = y + st * reach
            tvx = vx - w * st * reach
            tvy = vy + w * ct * reach
            gfx = -rc[GRIP_STIFFNESS] * (bx - tx) - rc[GRIP_DAMPING] * (bvx - tvx)
            gfy = -rc[GRIP_STIFFNESS] * (by - ty) - rc[GRIP_DAMPING] * (bvy - tvy)
            norm = math.hypot(gfx, gfy)
            if norm > grip:
                gfx *= grip / norm
                gfy *= grip / norm
            ball_fx += gfx
            ball_fy += gfy
            fx -= gfx
            fy -= gfy
            torque -= (ct * reach) * gfy - (st * reach) * gfx
        forces[i, 0] = fx
        forces[i, 1] = fy
        forces[i, 2] = torque

    # Rolling resistance: a constant deceleration that stops the ball, never reverses it.
    speed = math.hypot(bvx, bvy)
    decel = ball_c[BALL_DECELERATION]
    mass = ball_c[BALL_MASS]
    if speed > decel * dt:
        ball_fx -= mass * decel * bvx / speed
        ball_fy -= mass * decel * bvy / speed
    elif speed > 0.0:
        ball_fx -= mass * bvx / dt
        ball_fy -= mass * bvy / dt
    forces[ball, 0] = ball_fx
    forces[ball, 1] = ball_fy
    forces[ball, 2] = -ball_c[BALL_INERTIA] * bodies[ball, cw] / ball_c[BALL_SPIN_DECAY]


# --- whole substeps in compiled code ------------------------------------------------------
# From Python a substep is four calls (this kernel, pymunk's bulk force write, Space.step,
# its bulk state read), each costing more in the call than in the work. ``run_substeps``
# loops over substeps here and calls chipmunk's C functions through their addresses, which
# ``ubot_env.world`` looks up and passes in (and says when this may replace Space.step).
# It lives beside the kernel because numba's cache checks only a function's own file:
# editing the kernel must recompile this loop too.

# Columns of the address table ``run_substeps`` takes (int64, filled by ubot_env.world).
C_EACH_BODY = 0  # cpSpaceEachBody(space, iterator, data)
C_SPACE_STEP = 1  # cpSpaceStep(space, dt)
C_SPACE = 2  # the cpSpace*
C_SET_ITERATOR = 3  # pymunk.batch's body iterator that writes forces ...
C_SET_DATA = 4  # ... from this pmBatchedData (the force buffer)
C_GET_ITERATOR = 5  # pymunk.batch's body iterator that reads state ...
C_GET_DATA = 6  # ... into this pmBatchedData (the read buffer)
C_FORCES_NUM = 7  # address of the force buffer's element count (a C int)
C_STATE_NUM = 8  # address of the read buffer's element count (a C int)
C_N_FORCES = 9  # the force buffer's full element count
N_C_ADDRESSES = 10


@intrinsic
def _call_each_body(typingctx, function, space, iterator, data):
    """``function(space, iterator, data)`` for C ``void f(void *, void *, void *)``; all ints."""
    sig = types.void(function, space, iterator, data)

    def codegen(context, builder, signature, args):
        void_p = ir.IntType(8).as_pointer()
        fn_type = ir.FunctionType(ir.VoidType(), [void_p, void_p, void_p])
        fn = builder.inttoptr(args[0], fn_type.as_pointer())
        builder.call(fn, [builder.inttoptr(a, void_p) for a in args[1:]])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _call_space_step(typingctx, function, space, dt):
    """``function(space, dt)`` for C ``void f(void *, double)``; function and space are ints."""
    sig = types.void(function, space, dt)

    def codegen(context, builder, signature, args):
        void_p = ir.IntType(8).as_pointer()
        fn_type = ir.FunctionType(ir.VoidType(), [void_p, ir.DoubleType()])
        fn = builder.inttoptr(args[0], fn_type.as_pointer())
        builder.call(fn, [builder.inttoptr(args[1], void_p), args[2]])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _store_c_int(typingctx, address, value):
    """Store ``value`` as a 32-bit C int at ``address`` (an int)."""
    sig = types.void(address, value)

    def codegen(context, builder, signature, args):
        c_int = ir.IntType(32)
        builder.store(builder.trunc(args[1], c_int), builder.inttoptr(args[0], c_int.as_pointer()))
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True)
def run_substeps(n, bodies, layout, n_robots, duties, dribbler, wheel_c, robot_c, ball_c,
                 wheel_s, forces, encoders, dt, max_travel, c):
    """``n`` whole substeps: per piece, this kernel, the force write, ``cpSpaceStep``, the
    state read, exactly as ``World.step`` does them from Python (``c``: the C address
    table, columns ``C_*``). ``bodies`` is the read buffer's memory, so it stays current."""
    each, step, space = c[C_EACH_BODY], c[C_SPACE_STEP], c[C_SPACE]
    forces_num, state_num, n_forces = c[C_FORCES_NUM], c[C_STATE_NUM], c[C_N_FORCES]
    cv = layout[2]
    for _ in range(n):
        pieces = ball_splits(bodies, n_robots, cv, dt, max_travel)
        h = dt / pieces
        for _ in range(pieces):
            plant_substep(bodies, layout, n_robots, duties, dribbler, wheel_c, robot_c, ball_c,
                          wheel_s, forces, encoders, h)
            # pymunk.batch.set_space_bodies: the iterator walks the buffer from element 0.
            _store_c_int(forces_num, 0)
            _call_each_body(each, space, c[C_SET_ITERATOR], c[C_SET_DATA])
            _store_c_int(forces_num, n_forces)
            _call_space_step(step, space, h)
            # pymunk.batch.get_space_bodies after Buffer.clear(): it appends from element 0.
            _store_c_int(state_num, 0)
            _call_each_body(each, space, c[C_GET_ITERATOR], c[C_GET_DATA])
