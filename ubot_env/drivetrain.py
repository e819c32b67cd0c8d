"""The per-substep plant kernel: twelve motor–gearbox–wheel drives, dribblers and the ball.

One compiled call per physics substep computes, for every robot, the three
wheels' traction forces and the dribbler's grip, and for the ball its rolling
resistance, and writes them as body forces for pymunk to integrate. pymunk
does the rigid bodies and the contacts; this kernel does what pymunk has no
notion of. The robot's top speed and acceleration come out of it: nothing
downstream caps them.

Each wheel drive, from the battery to the carpet:

* **Battery**: an open-circuit voltage behind an internal resistance; the three
  bridges and the electronics draw from it, so the bus sags under load (the
  substep uses the previous substep's supply current).
* **Driver**: a sign-magnitude PWM H-bridge with brake-mode decay, so duty ``u``
  puts ``u·V_bus`` on the terminals and duty 0 shorts the motor; its MOSFETs'
  on-resistance is in series with the armature, and its current regulation
  holds the current at ``current_limit`` (the torque is then fixed). The battery
  supplies ``u·i``.
* **Motor**: armature ``u·V_bus = i·(R + R_on) + Ke·N·ω_m``, torque at the
  output ``η·N·Kt·i``, against viscous and dry friction (stiction at rest, then
  Coulomb friction). Integrated implicitly, so the stiff back-EMF damping is
  stable at any substep; dry friction holds a shaft at exactly zero.
* **Backlash**: the motor side (rotor inertia reflected through the gearbox)
  and the wheel side are two inertias joined by a dead band of ``backlash``
  radians. Inside the band they move freely; at its edge, while the motor
  pushes into it, they move as one (a plastic impact on engagement). The
  encoder sits on the motor shaft, so every reversal reads up to one band of
  travel the wheel never made — one source of the paper's dead-reckoning drift.
* **Contact**: the rim's speed ``r·ω_w`` against the ground speed of the
  contact point along the drive direction gives a creep force
  ``c·(r·ω_w − v_c)``, clipped to the traction limit ``μ·N_k`` with the wheel's
  own normal load (the centre of mass is off centre in a robot as built): hard
  acceleration slips — the other source of drift. Rolling resistance brakes the
  wheel; the rollers across it roll with rolling resistance and bearing drag.
  The contact alternates between the two roller rows, so the wheel's lever arm
  about the centre varies by ± the row offset as it turns.

Each wheel's position, drive direction and rolling radius are the robot's as
built (``RobotParams.wheel_geometry``), which the firmware does not know: it
dead-reckons with the design. Positions are taken from the centre of mass,
about which pymunk turns the body, and pymunk's body velocity is that of the
centre of mass.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic

from ubot_env.params import BallParams, RobotParams

# Columns of the per-wheel constants, shape (robots, 3, N_WHEEL_CONSTANTS).
J_MOTOR = 0  # kg·m²; rotor inertia reflected to the output shaft
J_WHEEL = 1  # kg·m²; wheel inertia
KT_OUT = 2  # N·m/A; η·N·Kt, output torque per ampere
KE_OUT = 3  # V·s/rad; N·Ke, back-EMF per output-shaft rad/s
R_TOTAL = 4  # Ω; armature plus the bridge's on-resistance
CURRENT_LIMIT = 5  # A; the bridge's current regulation
COULOMB = 6  # N·m at the output shaft; dry friction of motor and gearbox
STICTION = 7  # N·m at the output shaft; breakaway from rest
VISCOUS = 8  # N·m·s/rad at the output shaft
RADIUS = 9  # m; rolling radius as built
SLIP_DAMPING = 10  # N/(m/s)
TRACTION_LIMIT = 11  # N; μ times the wheel's normal load
ROLLING = 12  # N; rolling resistance at the rim, C_rr times the normal load
ROLLER_COULOMB = 13  # N; the free rollers' rolling resistance, sideways
ROLLER_DAMPING = 14  # N/(m/s)
HALF_BACKLASH = 15  # rad
COUNTS_PER_RAD = 16  # encoder counts per motor-side radian at the output shaft
DRIVE_ANGLE = 17  # rad; drive direction in the robot frame
LEVER = 18  # m; (contact − centre of mass) × drive direction: the drive's lever arm
ALONG = 19  # m; (contact − centre of mass) · drive direction
ROW_OFFSET = 20  # m; lever-arm swing as the contact alternates between roller rows
ROW_RATE = 21  # 1; row changes per wheel radian / 2: rollers per row
N_WHEEL_CONSTANTS = 22

# Columns of the per-robot constants, shape (robots, N_ROBOT_CONSTANTS).
FRONT_OFFSET = 0  # m
MOUTH_HALF_WIDTH = 1  # m
SENSOR_RANGE = 2  # m
CAPTURE_GAP = 3  # m
GRIP_FORCE = 4  # N at full dribbler duty
GRIP_STIFFNESS = 5  # N/m
GRIP_DAMPING = 6  # N·s/m
COM_X = 7  # m; centre of mass from the body's centre, robot frame
COM_Y = 8  # m
BATTERY_VOLTAGE = 9  # V, open circuit
BATTERY_RESISTANCE = 10  # Ω
BASE_CURRENT = 11  # A; the electronics' own draw
N_ROBOT_CONSTANTS = 12

# Columns of the per-robot state, shape (robots, N_ROBOT_STATE).
SUPPLY_CURRENT = 0  # A drawn from the battery over the last substep
BUS_VOLTAGE = 1  # V at the bridges over the last substep
N_ROBOT_STATE = 2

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
CURRENT = 4  # A in the armature
N_WHEEL_STATE = 5


def wheel_constants(robot: RobotParams) -> np.ndarray:
    """The kernel's per-wheel constants for one robot as built, shape (3, N_WHEEL_CONSTANTS)."""
    m, w, d = robot.motor, robot.wheel, robot.driver
    n, eta = m.gear_ratio, m.gear_efficiency
    cx, cy = robot.build.com_offset
    loads = robot.wheel_normal_loads()
    out = np.zeros((3, N_WHEEL_CONSTANTS))
    for k, ((x, y, drive, radius), built) in enumerate(
            zip(robot.wheel_geometry(), robot.build.wheels, strict=True)):
        row = out[k]
        constant = 1.0 + built.motor_constant
        row[J_MOTOR] = m.rotor_inertia * n * n
        row[J_WHEEL] = w.inertia
        row[KT_OUT] = eta * n * m.kt * constant
        row[KE_OUT] = n * m.ke * constant
        row[R_TOTAL] = m.resistance * (1.0 + built.motor_resistance) + d.on_resistance
        row[CURRENT_LIMIT] = d.current_limit
        row[COULOMB] = m.coulomb_friction * n
        row[STICTION] = m.stiction * n
        row[VISCOUS] = m.viscous_friction * n * n
        row[RADIUS] = radius
        row[SLIP_DAMPING] = w.slip_damping
        row[TRACTION_LIMIT] = w.traction_friction * loads[k]
        row[ROLLING] = w.rolling_resistance * loads[k]
        row[ROLLER_COULOMB] = w.roller_resistance * loads[k]
        row[ROLLER_DAMPING] = w.roller_damping
        row[HALF_BACKLASH] = m.backlash / 2.0
        row[COUNTS_PER_RAD] = m.counts_per_wheel_rev / (2.0 * math.pi)
        row[DRIVE_ANGLE] = drive
        px, py = x - cx, y - cy
        row[LEVER] = px * math.sin(drive) - py * math.cos(drive)
        row[ALONG] = px * math.cos(drive) + py * math.sin(drive)
        row[ROW_OFFSET] = w.row_offset
        row[ROW_RATE] = w.rollers_per_row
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
    out[COM_X], out[COM_Y] = robot.build.com_offset
    out[BATTERY_VOLTAGE] = robot.battery.voltage
    out[BATTERY_RESISTANCE] = robot.battery.internal_resistance
    out[BASE_CURRENT] = robot.battery.electronics_current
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
def _clip(x, limit):
    return min(max(x, -limit), limit)


@njit(cache=True, inline="always")
def _dry_step(j, momentum, a, b, coulomb, stiction, was_at_rest, dt):
    """ω' from ``j·ω' = momentum + dt·(a − b·ω' − T·sign ω')``: dry friction T is the
    stiction while the shaft was at rest, Coulomb friction once it moves; a shaft whose
    drive cannot beat it stays (or comes to rest) at exactly 0."""
    hold = stiction if was_at_rest else coulomb
    drive = momentum + dt * a
    if drive > dt * hold:
        return (drive - dt * coulomb) / (j + dt * b)
    if drive < -dt * hold:
        return (drive + dt * coulomb) / (j + dt * b)
    return 0.0


@njit(cache=True)
def _wheel_step(c, s, duty, bus_voltage, v_contact, dt):
    """Advance one drive by ``dt`` given the contact's ground speed; return the traction
    force. Leaves the armature current in ``s[CURRENT]``."""
    r = c[RADIUS]
    k = c[SLIP_DAMPING]
    f_max = c[TRACTION_LIMIT]
    jm = c[J_MOTOR]
    jw = c[J_WHEEL]
    om = s[OMEGA_MOTOR]
    ow = s[OMEGA_WHEEL]
    gap = s[GAP]
    half = c[HALF_BACKLASH]
    # The motor as torque a − b·ω' (implicit in the back-EMF), or held at the current limit.
    drive_v = duty * bus_voltage
    r_total = c[R_TOTAL]
    kt = c[KT_OUT]
    ke = c[KE_OUT]
    limit = c[CURRENT_LIMIT]
    current = (drive_v - ke * om) / r_total
    if current > limit:
        a, b_emf, held = kt * limit, 0.0, limit
    elif current < -limit:
        a, b_emf, held = -kt * limit, 0.0, -limit
    else:
        a, b_emf, held = kt * drive_v / r_total, kt * ke / r_total, 0.0
    b = b_emf + c[VISCOUS]
    tc, ts = c[COULOMB], c[STICTION]
    rolling = r * c[ROLLING]  # N·m on the wheel side, against its turning

    # Each side alone (implicit in its own damping), to decide engagement.
    om_free = _dry_step(jm, jm * om, a, b, tc, ts, om == 0.0, dt)
    ow_free = _dry_step(jw, jw * ow, r * k * v_contact, r * r * k, rolling, rolling,
                        ow == 0.0, dt)
    engaged = half <= 0.0 or (gap >= half and om_free >= ow_free) or (
        gap <= -half and om_free <= ow_free
    )
    if engaged:
        j = jm + jw
        at_rest = om == 0.0 and ow == 0.0
        omega = _dry_step(j, j * om, a + r * k * v_contact, b + r * r * k, tc + rolling,
                          ts + rolling, at_rest, dt)
        force = k * (r * omega - v_contact)
        if abs(force) > f_max:
            force = _clip(force, f_max)
            omega = _dry_step(j, j * om, a - r * force, b, tc + rolling, ts + rolling,
                              at_rest, dt)
        s[OMEGA_MOTOR] = omega
        s[OMEGA_WHEEL] = omega
    else:
        force = k * (r * ow_free - v_contact)
        if abs(force) > f_max:
            force = _clip(force, f_max)
            ow_free = _dry_step(jw, jw * ow, -r * force, 0.0, rolling, rolling, ow == 0.0, dt)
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
    s[CURRENT] = held if held != 0.0 else (drive_v - ke * s[OMEGA_MOTOR]) / r_total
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
def read_out(bodies, layout, n_robots, robot_c, ball_c, poses, sensed):
    """What the world's truth and sensors read between substeps, worked out once per state
    in compiled code rather than at every read: each robot's pose (x m, y m, θ rad wrapped
    to [−π, π)) into ``poses`` (n, 3), and its ball sensor (1.0 while the break-beam in the
    mouth sees the ball, else 0.0) into ``sensed`` (n,). Python's float ``%`` and numba's
    are the same operation (fmod, then the divisor's sign), as are the mouth's."""
    ca, cp = layout[0], layout[1]
    ball = n_robots
    bx = bodies[ball, cp]
    by = bodies[ball, cp + 1]
    ball_r = ball_c[BALL_RADIUS]
    for i in range(n_robots):
        theta = bodies[i, ca]
        x = bodies[i, cp]
        y = bodies[i, cp + 1]
        poses[i, 0] = x
        poses[i, 1] = y
        poses[i, 2] = (theta + math.pi) % (2 * math.pi) - math.pi
        rc = robot_c[i]
        gap, lateral = mouth_coordinates(x, y, theta, bx, by, rc[FRONT_OFFSET], ball_r)
        seen = abs(lateral) <= rc[MOUTH_HALF_WIDTH] and -ball_r <= gap <= rc[SENSOR_RANGE]
        sensed[i] = 1.0 if seen else 0.0


ROLLER_CREEP = 0.01  # m/s; ours: below this sideways speed the rollers' rolling resistance
#                     fades linearly to zero (a dry force has no direction at rest)


@njit(cache=True)
def plant_substep(
    bodies, layout, n_robots, duties, dribbler, wheel_c, robot_c, ball_c, wheel_s, robot_s,
    forces, encoders, dt,
):
    """Compute every robot's and the ball's body force for the next ``dt`` substep.

    ``bodies`` is pymunk's batch record array (robots in rows ``0..n−1``, the
    ball in row ``n``) and ``layout`` the columns of angle, position (of the body's
    centre), velocity (of its centre of mass) and angular velocity in it. Writes
    ``forces`` (fx, fy, torque about the centre of mass, per dynamic body),
    ``encoders`` (integer counts) and ``robot_s`` (supply current, bus voltage).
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
        rc = robot_c[i]
        rs = robot_s[i]
        bus = rc[BATTERY_VOLTAGE] - rc[BATTERY_RESISTANCE] * (rs[SUPPLY_CURRENT]
                                                              + rc[BASE_CURRENT])
        if bus < 0.0:
            bus = 0.0
        supply = 0.0
        fx = 0.0
        fy = 0.0
        torque = 0.0
        for k in range(3):
            c = wheel_c[i, k]
            s = wheel_s[i, k]
            phi = theta + c[DRIVE_ANGLE]
            dx = math.cos(phi)
            dy = math.sin(phi)
            # The contact alternates between the roller rows: its lever arm swings.
            lever = c[LEVER] + c[ROW_OFFSET] * math.sin(
                c[ROW_RATE] * (s[ANGLE_MOTOR] - s[GAP]))
            v_contact = dx * vx + dy * vy + w * lever
            duty = min(max(duties[i, k], -1.0), 1.0)
            traction = _wheel_step(c, s, duty, bus, v_contact, dt)
            supply += duty * s[CURRENT]
            # Sideways (along the axle, l = (dy, −dx)) the rollers roll freely, with
            # rolling resistance and bearing drag.
            v_side = dy * vx - dx * vy - w * c[ALONG]
            lateral = -c[ROLLER_DAMPING] * v_side - c[ROLLER_COULOMB] * v_side / max(
                abs(v_side), ROLLER_CREEP)
            fx += dx * traction + dy * lateral
            fy += dy * traction - dx * lateral
            torque += lever * traction - c[ALONG] * lateral
            encoders[i, k] = math.floor(s[ANGLE_MOTOR] * c[COUNTS_PER_RAD])
        rs[SUPPLY_CURRENT] = supply
        rs[BUS_VOLTAGE] = bus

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
            # The roller's centre from the centre of mass, world frame.
            ox = ct * (reach - rc[COM_X]) + st * rc[COM_Y]
            oy = st * (reach - rc[COM_X]) - ct * rc[COM_Y]
            tvx = vx - w * oy
            tvy = vy + w * ox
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
            torque -= ox * gfy - oy * gfx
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
                 wheel_s, robot_s, forces, encoders, dt, max_travel, c, poses, sensed):
    """``n`` whole substeps: per piece, this kernel, the force write, ``cpSpaceStep``, the
    state read, exactly as ``World.step`` does them from Python (``c``: the C address
    table, columns ``C_*``), then ``read_out`` into ``poses`` and ``sensed``. ``bodies``
    is the read buffer's memory, so it stays current."""
    each, step, space = c[C_EACH_BODY], c[C_SPACE_STEP], c[C_SPACE]
    forces_num, state_num, n_forces = c[C_FORCES_NUM], c[C_STATE_NUM], c[C_N_FORCES]
    cv = layout[2]
    for _ in range(n):
        pieces = ball_splits(bodies, n_robots, cv, dt, max_travel)
        h = dt / pieces
        for _ in range(pieces):
            plant_substep(bodies, layout, n_robots, duties, dribbler, wheel_c, robot_c, ball_c,
                          wheel_s, robot_s, forces, encoders, h)
            # pymunk.batch.set_space_bodies: the iterator walks the buffer from element 0.
            _store_c_int(forces_num, 0)
            _call_each_body(each, space, c[C_SET_ITERATOR], c[C_SET_DATA])
            _store_c_int(forces_num, n_forces)
            _call_space_step(step, space, h)
            # pymunk.batch.get_space_bodies after Buffer.clear(): it appends from element 0.
            _store_c_int(state_num, 0)
            _call_each_body(each, space, c[C_GET_ITERATOR], c[C_GET_DATA])
    read_out(bodies, layout, n_robots, robot_c, ball_c, poses, sensed)



# --- worlds' substeps by address ------------------------------------------------------------
# ``run_substeps_many`` steps one world (``World.step``) or several (``ubot_env.lockstep``). A
# world reaches it as one row of int64s: the address and shape of each array run_substeps
# takes, in its argument order (MANY_ARRAYS), then the robot count; dt and the ball's
# largest travel come in a float row. Rows of addresses, not lists of arrays: numba would
# unbox every array of every world at every call.
MANY_ARRAYS = ("bodies", "layout", "duties", "dribbler", "wheel_c", "robot_c", "ball_c",
               "wheel_s", "robot_s", "forces", "encoders", "table", "poses", "sensed")
MANY_INT64 = ("layout", "encoders", "table")  # the rest are float64
MANY_SLOT = 4  # per array: address, then up to three dimensions (unused ones 1)
MANY_N_ROBOTS = len(MANY_ARRAYS) * MANY_SLOT  # the row's last column
MANY_ROW = MANY_N_ROBOTS + 1


def many_row(arrays, n_robots):
    """The int64 row of one world for ``run_substeps_many``: ``arrays`` by MANY_ARRAYS,
    each C-contiguous, of float64 (int64 for MANY_INT64). The arrays must outlive it."""
    row = np.ones(MANY_ROW, dtype=np.int64)
    for k, (name, array) in enumerate(zip(MANY_ARRAYS, arrays, strict=True)):
        dtype = np.int64 if name in MANY_INT64 else np.float64
        if array.dtype != dtype or not array.flags.c_contiguous or array.ndim > MANY_SLOT - 1:
            raise ValueError(f"many_row: {name} must be a C-contiguous {np.dtype(dtype).name} "
                             f"array of at most {MANY_SLOT - 1} dimensions")
        row[k * MANY_SLOT] = array.ctypes.data
        row[k * MANY_SLOT + 1: k * MANY_SLOT + 1 + array.ndim] = array.shape
    row[MANY_N_ROBOTS] = n_robots
    return row


@intrinsic
def _as_pointer(typingctx, address, like):
    """The int ``address`` as a pointer to ``like``'s type (float64 or int64)."""
    target = like if isinstance(like, types.Number) else types.float64
    sig = types.CPointer(target)(address, like)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

    return sig, codegen


@njit(cache=True)
def _view1(row, k, like):
    return carray(_as_pointer(row[k * MANY_SLOT], like), (row[k * MANY_SLOT + 1],))


@njit(cache=True)
def _view2(row, k, like):
    return carray(_as_pointer(row[k * MANY_SLOT], like),
                  (row[k * MANY_SLOT + 1], row[k * MANY_SLOT + 2]))


@njit(cache=True)
def _view3(row, k, like):
    return carray(_as_pointer(row[k * MANY_SLOT], like),
                  (row[k * MANY_SLOT + 1], row[k * MANY_SLOT + 2], row[k * MANY_SLOT + 3]))


@njit(cache=True)
def run_substeps_many(n, rows, floats):
    """``n`` substeps of each world, world after world, in one call: ``run_substeps(n, ...)``
    on the arrays that world ``k``'s row ``rows[k]`` (``many_row``) points at, with
    ``floats[k]`` = (dt, the ball's largest travel per piece)."""
    f, i = 0.0, 0
    for k in range(rows.shape[0]):
        r = rows[k]
        run_substeps(n, _view2(r, 0, f), _view1(r, 1, i), r[MANY_N_ROBOTS], _view2(r, 2, f),
                     _view1(r, 3, f), _view3(r, 4, f), _view2(r, 5, f), _view1(r, 6, f),
                     _view3(r, 7, f), _view2(r, 8, f), _view2(r, 9, f), _view2(r, 10, i),
                     floats[k, 0], floats[k, 1], _view1(r, 11, i), _view2(r, 12, f),
                     _view1(r, 13, f))
