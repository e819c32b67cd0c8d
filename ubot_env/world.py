"""The physical world: the field, the ball and the U-bots' bodies, drives and ball handling.

``World`` is the plant only: it knows motor duties, dribbler duties and kicker
pulses in, and encoder counts, the ball sensor and true poses out. Firmware,
vision and links sit on top of it (``ubot_env.sim_hal`` and friends). Time is
an integer count of substeps; motor duties hold until changed, which the
firmware does once per 20 ms tick.

Speed matters here (the whole 2v2 stack must run far faster than real time),
so a substep is four steps: one compiled kernel for all twelve wheel drives,
the dribblers and the ball's rolling resistance (``ubot_env.drivetrain``),
write the forces in bulk with ``pymunk.batch``, ``Space.step``, and read every
body back in bulk. Nothing is allocated per substep, and ``step`` runs all
four in compiled code, calling chipmunk's C functions directly
(``drivetrain.run_substeps``), whenever the space has nothing that pymunk's
Python ``Space.step`` would have to handle (see ``_NativeSpace``). A substep
in which the ball would travel more than ``TimingParams.max_ball_travel`` is
cut into equal pieces, so a fast ball never sinks deep into what it hits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pymunk
import pymunk.batch as batch

from controllers.param_checks import ParameterError
from ubot_env import drivetrain as dt_
from ubot_env import space_snapshot
from ubot_env.field import add_field
from ubot_env.params import RobotParams, WorldParams
from ubot_env.plant_port import NativeSteps, PlantClock, PlantPort, QuietSpace

ROBOT_COLLISION = 10
BALL_COLLISION = 11

_READ_FIELDS = (
    batch.BodyFields.ANGLE
    | batch.BodyFields.POSITION
    | batch.BodyFields.VELOCITY
    | batch.BodyFields.ANGULAR_VELOCITY
)
_WRITE_FIELDS = batch.BodyFields.FORCE | batch.BodyFields.TORQUE


def robot_outline(params: RobotParams, arc_segments: int = 20) -> list[tuple[float, float]]:
    """The body's outline in the robot frame: a circle cut flat at the front (x forward)."""
    half = math.acos(params.front_offset / params.radius)
    points = []
    for j in range(arc_segments + 1):
        a = half + (2 * math.pi - 2 * half) * j / arc_segments
        points.append((params.radius * math.cos(a), params.radius * math.sin(a)))
    return points


class _NativeSpace:
    """The C side of a space, for ``drivetrain.run_substeps``: the address table it calls.

    It needs pymunk's cffi internals (``pymunk.batch``'s ``ffi``/``lib``, a space's and a
    buffer's C pointers); a pymunk without them leaves ``table`` None and ``World.step``
    keeps to the Python calls. Calling ``cpSpaceStep`` directly skips what pymunk's
    ``Space.step`` does around it: pending adds and removes (only made inside collision
    callbacks), post-step callbacks, a mass check of newly added bodies and letting go of
    removed shapes. ``quiet`` says when there is none of that to do (collision handlers
    count: their callbacks may queue such work); otherwise ``World.step`` takes the
    Python path.
    """

    __slots__ = ("_space", "_keep", "table", "is_quiet")

    def __init__(self, space: pymunk.Space, forces: batch.Buffer, reads: batch.Buffer) -> None:
        self._space = space
        self.is_quiet = QuietSpace(space)  # compiled: the stepping calls it every substep
        self.table: np.ndarray | None = None
        ffi, lib = getattr(batch, "ffi", None), getattr(batch, "lib", None)
        if ffi is None or lib is None:  # pragma: no cover - a pymunk without them
            return
        try:
            num = dict(ffi.typeof("pmFloatArray").fields)["num"]
            if num.type is not ffi.typeof("int") or ffi.sizeof("int") != 4:
                return  # pragma: no cover - a pymunk whose buffers differ
            write, read = ffi.new("pmBatchedData *"), ffi.new("pmBatchedData *")
            for data, fields, buffer in ((write, _WRITE_FIELDS, forces),
                                         (read, _READ_FIELDS, reads)):
                data.fields = fields.value
                data.floatArray, data.intArray = buffer._float_arr, buffer._int_arr
            self._keep = (write, read)  # C memory the table points at

            def address(cdata) -> int:
                return int(ffi.cast("uintptr_t", cdata))

            table = np.zeros(dt_.N_C_ADDRESSES, dtype=np.int64)
            table[dt_.C_EACH_BODY] = address(ffi.addressof(lib, "cpSpaceEachBody"))
            table[dt_.C_SPACE_STEP] = address(ffi.addressof(lib, "cpSpaceStep"))
            table[dt_.C_SPACE] = address(space._space)
            table[dt_.C_SET_ITERATOR] = address(
                ffi.addressof(lib, "pmSpaceBodySetIteratorFuncBatched"))
            table[dt_.C_SET_DATA] = address(write)
            table[dt_.C_GET_ITERATOR] = address(
                ffi.addressof(lib, "pmSpaceBodyGetIteratorFuncBatched"))
            table[dt_.C_GET_DATA] = address(read)
            table[dt_.C_FORCES_NUM] = address(forces._float_arr) + num.offset
            table[dt_.C_STATE_NUM] = address(reads._float_arr) + num.offset
            table[dt_.C_N_FORCES] = forces._float_arr.num
        except (AttributeError, KeyError, TypeError, ffi.error):  # pragma: no cover
            return
        self.table = table

    def quiet(self) -> bool:
        """Whether ``cpSpaceStep`` alone now does all that ``Space.step`` would."""
        return self.is_quiet()


@dataclass(frozen=True)
class WorldState:
    """A copy of the true state (debugging, rewards, tests): never a policy's observation."""

    time_ms: int
    robot_poses: np.ndarray  # (n, 3): x m, y m, θ rad in (−π, π]
    robot_velocities: np.ndarray  # (n, 3): vx m/s, vy m/s, ω rad/s, world frame
    ball: np.ndarray  # (4,): x m, y m, vx m/s, vy m/s
    wheel_speeds: np.ndarray  # (n, 3): rim speed of each wheel, m/s
    motor_speeds: np.ndarray  # (n, 3): motor side at the output shaft times r, m/s
    encoders: np.ndarray  # (n, 3): integer counts
    ball_seen: np.ndarray  # (n,): ball sensor
    motor_currents: np.ndarray  # (n, 3): armature current, A
    bus_voltages: np.ndarray  # (n,): battery voltage at the bridges, V


class World:
    """A pymunk field with a ball and ``len(robots)`` U-bots.

    Args:
        params: field, ball and timing.
        robots: one ``RobotParams`` per robot, or a count of default robots.
    """

    def __init__(self, params: WorldParams | None = None,
                 robots: Sequence[RobotParams] | int = 4) -> None:
        self.params = params if params is not None else WorldParams()
        if isinstance(robots, int):
            if robots < 0:
                raise ParameterError(f"World robots must be >= 0 (got {robots})")
            robots = [RobotParams()] * robots
        self.robot_params: tuple[RobotParams, ...] = tuple(robots)
        n = self.n_robots = len(self.robot_params)
        timing = self.params.timing
        self.dt = timing.substep_s
        self.substeps_per_tick = timing.substeps_per_tick
        self._max_ball_travel = timing.max_ball_travel

        space = self.space = pymunk.Space()
        space.iterations = timing.solver_iterations
        space.collision_slop = timing.collision_slop
        space.gravity = (0.0, 0.0)
        self.field_shapes = add_field(space, self.params.field)

        self._robot_bodies: list[pymunk.Body] = []
        for rp in self.robot_params:
            body = pymunk.Body(rp.mass, rp.inertia)
            body.center_of_gravity = rp.build.com_offset
            shape = pymunk.Poly(body, robot_outline(rp))
            shape.elasticity = rp.elasticity
            shape.friction = rp.friction
            shape.collision_type = ROBOT_COLLISION
            space.add(body, shape)
            self._robot_bodies.append(body)
        bp = self.params.ball
        self._ball_body = pymunk.Body(bp.mass, bp.inertia)
        ball_shape = pymunk.Circle(self._ball_body, bp.radius)
        ball_shape.elasticity = bp.elasticity
        ball_shape.friction = bp.friction
        ball_shape.collision_type = BALL_COLLISION
        space.add(self._ball_body, ball_shape)

        # Kernel constants and state; the arrays are reused for the world's life.
        self._wheel_c = np.stack([dt_.wheel_constants(rp) for rp in self.robot_params]) \
            if n else np.zeros((0, 3, dt_.N_WHEEL_CONSTANTS))
        self._robot_c = np.stack([dt_.robot_constants(rp) for rp in self.robot_params]) \
            if n else np.zeros((0, dt_.N_ROBOT_CONSTANTS))
        self._ball_c = dt_.ball_constants(bp)
        self._wheel_s = np.zeros((n, 3, dt_.N_WHEEL_STATE))
        self._robot_s = np.zeros((n, dt_.N_ROBOT_STATE))
        self._duties = np.zeros((n, 3))  # signed PWM duty per wheel, held until changed
        self._dribbler = np.zeros(n)  # dribbler duty 0..1
        self._encoders = np.zeros((n, 3), dtype=np.int64)
        self._forces = np.zeros((n + 1, 3))
        # drivetrain.read_out's results, current with the bodies: true poses, ball sensors.
        self._poses = np.zeros((n, 3))
        self._sensed = np.zeros(n)
        self._last_kick_ms = [-10**9] * n  # when each last kicked, ms
        # Ball speed per force level, m/s, from each robot's kicker model and battery.
        self._kick_speeds = [rp.kicker.ball_speeds(rp.battery, bp.mass)
                             for rp in self.robot_params]
        # Shortest time between kicks per robot, ms (the kicker's recharge_time, worked
        # out once: a policy may ask for a kick every tick).
        self._recharge_ms = [rp.kicker.recharge_time * 1000.0 for rp in self.robot_params]
        self.kicks: list[tuple[int, int, int, float]] = []  # (time ms, robot, level, speed)
        # Substeps and ms since the start, in one compiled object: every HAL and link end
        # reads it at every tick, and the compiled step (NativeSteps) counts it on.
        self._clock = PlantClock(timing.substep_ms)

        layout = batch.get_body_layout(_READ_FIELDS)
        self._stride = layout.float_stride
        self._layout = np.array(
            [layout[batch.BodyFields.ANGLE][0], layout[batch.BodyFields.POSITION][0],
             layout[batch.BodyFields.VELOCITY][0], layout[batch.BodyFields.ANGULAR_VELOCITY][0]],
            dtype=np.int64,
        )
        self._ca, self._cp, self._cv, self._cw = (int(c) for c in self._layout)
        self._ball_radius = bp.radius
        # (front offset m, half the mouth's width m, ball sensor range m) per robot
        self._mouth_c = [(rp.front_offset, rp.mouth_width / 2, rp.ball_sensor_range)
                         for rp in self.robot_params]
        self._attach_buffers()
        # Until placed, robots stand in a row beside the field, facing the field.
        fp = self.params.field
        park_y = -(fp.half_width + fp.boundary_width + fp.referee_width / 2)
        for i in range(n):
            self.set_robot_pose(i, (i - (n - 1) / 2) * 0.3, park_y, math.pi / 2)

    def _attach_buffers(self) -> None:
        """The C buffers, addresses and views the stepping works through (all derived from
        the space and the arrays, so a copy rebuilds them: see ``__getstate__``)."""
        self._force_buffer = batch.Buffer()
        self._force_buffer.set_float_buf(self._forces.reshape(-1))
        self._read_buffer = batch.Buffer()
        self._native = _NativeSpace(self.space, self._force_buffer, self._read_buffer)
        self._check_body_order()
        self._read_buffer.clear()
        batch.get_space_bodies(self.space, _READ_FIELDS, self._read_buffer)
        # The read buffer keeps its memory from now on (same bodies, same size), so
        # one numpy view serves every substep.
        self._bodies = np.frombuffer(self._read_buffer.float_buf(), dtype=np.float64).reshape(
            -1, self._stride
        )
        self._read_out()
        # Item access without numpy's scalar machinery, for the per-robot accessors; the
        # firmware sets duties and reads encoders once a period (through the port).
        self._cells = memoryview(self._bodies)
        self._port = PlantPort(self._duties, self._dribbler, self._encoders, self._sensed)
        self._rows: tuple | None = None  # native_rows' cache
        # step()'s compiled path, which the arena calls itself; seated with the row.
        self._steps = NativeSteps(dt_.run_substeps_many, self._native.is_quiet, self._clock)
        # What step() works with, in one tuple: one unpack beats a dozen attribute reads
        # when the arena steps one substep at a time.
        self._stepping = (self._bodies, self._layout, self.n_robots, self._wheel_c,
                          self._robot_c, self._ball_c, self._wheel_s, self._robot_s,
                          self._forces, self._encoders, self.dt, self._max_ball_travel,
                          self._native.table)

    # --- copies -----------------------------------------------------------------------------
    # pickle and copy.deepcopy: the pymunk objects travel as one exact snapshot
    # (ubot_env.space_snapshot: pymunk's own pickling, cached contacts included), the
    # rest as it is, and what _attach_buffers derives is rebuilt. The original is re-seated
    # on the same snapshot, so that the two continue bit for bit alike: a restored space's
    # collision index is built afresh, and may visit contacts in another order than the
    # index the original grew step by step.
    _PHYSICS = ("space", "field_shapes", "_robot_bodies", "_ball_body")
    _DERIVED = ("_force_buffer", "_read_buffer", "_native", "_bodies", "_cells", "_port",
                "_stepping", "_rows", "_steps")

    def __getstate__(self) -> dict:
        snapshot = space_snapshot.take(self.space, [getattr(self, k) for k in self._PHYSICS[1:]])
        self._seat(snapshot)
        skip = self._PHYSICS + self._DERIVED
        state = {k: v for k, v in self.__dict__.items() if k not in skip}
        state["_physics_snapshot"] = snapshot
        return state

    def __setstate__(self, state: dict) -> None:
        state = dict(state)
        snapshot = state.pop("_physics_snapshot")
        self.__dict__.update(state)
        self._seat(snapshot)

    def _seat(self, snapshot: bytes) -> None:
        self.space, refs = space_snapshot.restore(snapshot)
        self.field_shapes, self._robot_bodies, self._ball_body = refs
        self._attach_buffers()

    def _check_body_order(self) -> None:
        ids = batch.Buffer()
        batch.get_space_bodies(self.space, batch.BodyFields.BODY_ID, ids)
        order = list(memoryview(ids.int_buf()).cast("P"))
        expected = [b.id for b in self._robot_bodies] + [self._ball_body.id]
        if order[: len(expected)] != expected:  # pragma: no cover - a pymunk change
            raise RuntimeError("pymunk.batch body order is not insertion order")

    def _read(self) -> None:
        self._read_buffer.clear()
        batch.get_space_bodies(self.space, _READ_FIELDS, self._read_buffer)
        self._read_out()

    def _read_out(self) -> None:
        """Poses and ball sensors from the bodies as read (the compiled step does the same
        after its last substep)."""
        dt_.read_out(self._bodies, self._layout, self.n_robots, self._robot_c, self._ball_c,
                     self._poses, self._sensed)

    # --- time -----------------------------------------------------------------------------
    @property
    def time_ms(self) -> int:
        return self._clock.time_ms

    @property
    def substeps(self) -> int:
        return self._clock.substeps

    @property
    def native_steps(self) -> NativeSteps:
        """``step``'s compiled path (``NativeSteps.step(n)`` steps as ``step(n)`` does, or
        does nothing and returns False): for compiled callers stepping one substep at a
        time (``ubot_env.arena``). The same object for the world's life between copies."""
        return self._steps

    def step(self, substeps: int | None = None) -> None:
        """Advance by ``substeps`` physics substeps (default: one 20 ms tick)."""
        n = self.substeps_per_tick if substeps is None else substeps
        if self._steps.step(n):  # the row made and the space quiet: compiled
            return
        if self._rows is None and self._make_rows() is not None and self._steps.step(n):
            return
        # The same, a call at a time, with pymunk's own Space.step.
        bodies, layout, nr, wc, rc, bc, ws, rs, forces, enc, dt, travel, _ = self._stepping
        duties, dribbler = self._duties, self._dribbler
        space, fbuf, rbuf = self.space, self._force_buffer, self._read_buffer
        kernel, cv = dt_.plant_substep, int(layout[2])
        for _ in range(n):
            pieces = dt_.ball_splits(bodies, nr, cv, dt, travel)
            h = dt / pieces
            for _ in range(pieces):
                kernel(bodies, layout, nr, duties, dribbler, wc, rc, bc, ws, rs, forces, enc,
                       h)
                batch.set_space_bodies(space, _WRITE_FIELDS, fbuf)
                space.step(h)
                rbuf.clear()
                batch.get_space_bodies(space, _READ_FIELDS, rbuf)
        self._read_out()
        self._clock.stepped(n)

    def native_rows(self) -> tuple | None:
        """This world as ``drivetrain.run_substeps_many`` takes it, for the compiled path:
        (a (1, MANY_ROW) int64 row of its arrays' addresses and shapes, a (1, 2) float row
        of dt and the ball's largest travel, then the duty and dribbler arrays the row
        points at), remade when someone replaced those arrays; None when only pymunk's
        Python ``Space.step`` would do now (see ``_NativeSpace.quiet``). ``step`` uses it,
        and so does ``ubot_env.lockstep``, which steps many worlds in one call and then
        calls :meth:`stepped` on each."""
        rows = self._rows
        if rows is None:
            rows = self._make_rows()
            if rows is None:  # pragma: no cover - a pymunk without the cffi internals
                return None
        return rows if self._native.quiet() else None

    def _make_rows(self) -> tuple | None:
        """native_rows' cache, made afresh (None without pymunk's cffi internals)."""
        bodies, layout, nr, wc, rc, bc, ws, rs, forces, enc, dt, travel, table = self._stepping
        if table is None:  # pragma: no cover - a pymunk without the cffi internals
            return None
        row = dt_.many_row((bodies, layout, self._duties, self._dribbler, wc, rc, bc, ws, rs,
                            forces, enc, table, self._poses, self._sensed), nr)
        self._rows = (row.reshape(1, -1), np.array([[dt, travel]]), self._duties,
                      self._dribbler)
        self._steps.seat(self._rows[0], self._rows[1])
        return self._rows

    def stepped(self, substeps: int) -> None:
        """Count ``substeps`` more substeps of the clock (``step`` does; so does whoever
        stepped this world's arrays from :meth:`native_rows` itself)."""
        self._clock.stepped(substeps)

    # --- actuators --------------------------------------------------------------------------
    # duties and dribbler are the arrays the plant reads; replacing one (world.duties = a)
    # re-seats the port and the compiled step's rows on it.
    @property
    def duties(self) -> np.ndarray:
        """Signed PWM duty per wheel, (n, 3), held until changed."""
        return self._duties

    @duties.setter
    def duties(self, value: np.ndarray) -> None:
        self._duties = value
        self._port = PlantPort(value, self._dribbler, self._encoders, self._sensed)
        self._rows = None  # the compiled step's row points at the old array
        self._steps.forget()

    @property
    def dribbler(self) -> np.ndarray:
        """Dribbler duty per robot, 0..1."""
        return self._dribbler

    @dribbler.setter
    def dribbler(self, value: np.ndarray) -> None:
        self._dribbler = value
        self._port = PlantPort(self._duties, value, self._encoders, self._sensed)
        self._rows = None
        self._steps.forget()

    @property
    def clock(self) -> PlantClock:
        """The clock compiled readers share (``clock.time_ms`` is ``time_ms``)."""
        return self._clock

    @property
    def port(self) -> PlantPort:
        """What a HAL reads and writes a period at a time (``ubot_env.sim_hal``); the same
        accessors as below, compiled."""
        return self._port

    def set_duties(self, robot: int, d1: float, d2: float, d3: float) -> None:
        """Set a robot's three motor duties (clipped to [−1, 1] by the drive)."""
        self._port.set_duties(robot, d1, d2, d3)

    def set_dribbler(self, robot: int, duty: float) -> None:
        """Set a robot's dribbler duty (clipped to [0, 1] by the drive)."""
        self._port.set_dribbler(robot, duty)

    def fire_kicker(self, robot: int, level: int) -> bool:
        """Pulse the solenoid at ``level`` (1..9). Returns whether it fired (charged).

        A ball within the plunger's reach in front of the mouth leaves along the
        robot's heading at the level's speed relative to the robot's mouth: the speed
        ``ubot_env.kicker`` computes for this robot's driver, solenoid and battery.
        """
        if level <= 0:
            return False
        now = self._clock.time_ms
        if now - self._last_kick_ms[robot] < self._recharge_ms[robot]:
            return False
        self._last_kick_ms[robot] = now
        rp = self.robot_params[robot]
        kicker = rp.kicker
        x, y, theta = self._pose_raw(robot)
        b = self._bodies[self.n_robots]
        cv = self._layout[2]
        gap, lateral = self._mouth(robot)
        speed = self._kick_speeds[robot][min(level, kicker.levels)]
        if abs(lateral) <= rp.mouth_width / 2 and -self.params.ball.radius <= gap <= kicker.reach:
            ct, st = math.cos(theta), math.sin(theta)
            reach = rp.front_offset + self.params.ball.radius
            # The mouth's own velocity, plus the kick along the heading; the sideways
            # part of the ball's velocity relative to the mouth is kept.
            mvx, mvy = self._point_velocity(robot, reach, 0.0)
            rel_lat = -st * (b[cv] - mvx) + ct * (b[cv + 1] - mvy)
            self._ball_body.velocity = (mvx + ct * speed - st * rel_lat,
                                        mvy + st * speed + ct * rel_lat)
            self._read()
            self.kicks.append((now, robot, level, speed))
        return True

    # --- sensors ----------------------------------------------------------------------------
    # The firmware reads these once a period per robot, so they use plain floats read
    # through memoryviews: for one robot, a numba call or numpy's scalar indexing costs
    # more than the arithmetic.
    def encoder_counts(self, robot: int) -> tuple[int, int, int]:
        """Integer quadrature counts per wheel since start (unbounded; a HAL wraps them)."""
        return self._port.encoder_counts(robot)

    def ball_sensor(self, robot: int) -> bool:
        """Whether the break-beam in the mouth sees the ball (``drivetrain.read_out``'s
        reading, made with every new state of the bodies)."""
        return self._port.ball_sensor(robot)

    def ball_sensors(self) -> list[float]:
        """Every robot's :meth:`ball_sensor`, 1.0 or 0.0, robot by robot."""
        return self._port.ball_sensors()

    def _mouth(self, robot: int) -> tuple[float, float]:
        """The ball relative to a robot's face: (surface gap m, lateral offset m).

        ``drivetrain.mouth_coordinates``, which the kernel uses, written out in the same
        operations, so it gives the same bits."""
        b, ca, cp = self._cells, self._ca, self._cp
        ball = self.n_robots
        x, y, theta = b[robot, cp], b[robot, cp + 1], b[robot, ca]
        dx = b[ball, cp] - x
        dy = b[ball, cp + 1] - y
        ct = math.cos(theta)
        st = math.sin(theta)
        return ct * dx + st * dy - self._mouth_c[robot][0] - self._ball_radius, -st * dx + ct * dy

    # --- truth and teleports ------------------------------------------------------------------
    def _pose_raw(self, robot: int) -> tuple[float, float, float]:
        b, cp = self._cells, self._cp
        return b[robot, cp], b[robot, cp + 1], b[robot, self._ca]

    def robot_poses(self) -> np.ndarray:
        """True poses of all robots, (n, 3): x m, y m, θ rad wrapped to [−π, π).

        A copy of ``drivetrain.read_out``'s, made with every new state of the bodies: the
        referee, the rewards and the camera ask for them every tick."""
        return self._poses.copy()

    def ball_at_mouth(self, robot: int, gap: float = 0.002) -> tuple[float, float]:
        """Where the ball sits in a robot's mouth, ``gap`` (m) clear of its flat face."""
        x, y, theta = self._pose_raw(robot)
        reach = self.robot_params[robot].front_offset + self.params.ball.radius + gap
        return x + reach * math.cos(theta), y + reach * math.sin(theta)

    def robot_pose(self, robot: int) -> tuple[float, float, float]:
        """True pose (x m, y m, θ rad wrapped to (−π, π])."""
        x, y, theta = self._pose_raw(robot)
        return x, y, math.remainder(theta, 2 * math.pi)

    def robot_velocity(self, robot: int) -> tuple[float, float, float]:
        """True world-frame velocity of the robot's centre (vx m/s, vy m/s, ω rad/s)."""
        vx, vy = self._point_velocity(robot, 0.0, 0.0)
        return vx, vy, self._cells[robot, self._cw]

    def _point_velocity(self, robot: int, px: float, py: float) -> tuple[float, float]:
        """World velocity of the robot-frame point (px, py) m from the robot's centre.

        pymunk's body velocity is its centre of mass's, which sits ``build.com_offset``
        from the centre in a robot as built."""
        b, cv = self._cells, self._cv
        w = b[robot, self._cw]
        rc = self._robot_c[robot]
        ox, oy = px - rc[dt_.COM_X], py - rc[dt_.COM_Y]
        if ox == 0.0 and oy == 0.0:
            return b[robot, cv], b[robot, cv + 1]
        theta = b[robot, self._ca]
        ct, st = math.cos(theta), math.sin(theta)
        return (b[robot, cv] - w * (st * ox + ct * oy), b[robot, cv + 1] + w * (ct * ox - st * oy))

    def ball_state(self) -> tuple[float, float, float, float]:
        """True ball (x m, y m, vx m/s, vy m/s)."""
        b, ball, cp, cv = self._cells, self.n_robots, self._cp, self._cv
        return b[ball, cp], b[ball, cp + 1], b[ball, cv], b[ball, cv + 1]

    def ball_xy(self) -> tuple[float, float]:
        """True ball position (x m, y m): ``ball_state()[:2]``."""
        b, ball, cp = self._cells, self.n_robots, self._cp
        return b[ball, cp], b[ball, cp + 1]

    def set_robot_pose(self, robot: int, x: float, y: float, theta: float,
                       vx: float = 0.0, vy: float = 0.0, omega: float = 0.0) -> None:
        """Teleport a robot; its wheels take the speeds that roll without slip."""
        for name, value in (("x", x), ("y", y), ("theta", theta), ("vx", vx), ("vy", vy),
                            ("omega", omega)):
            if not math.isfinite(value):
                raise ValueError(f"set_robot_pose: {name} must be finite (got {value!r})")
        body = self._robot_bodies[robot]
        # The angle first: with the centre of mass off the centre, setting the angle moves
        # the body about its centre of mass, and so its centre.
        body.angle = theta
        body.position = (x, y)
        # (vx, vy) is the centre's velocity; pymunk's is the centre of mass's.
        cx, cy = self._robot_c[robot, dt_.COM_X], self._robot_c[robot, dt_.COM_Y]
        ct, st = math.cos(theta), math.sin(theta)
        vx -= omega * (st * cx + ct * cy)
        vy += omega * (ct * cx - st * cy)
        body.velocity = (vx, vy)
        body.angular_velocity = omega
        for k in range(3):
            c = self._wheel_c[robot, k]
            phi = theta + c[dt_.DRIVE_ANGLE]
            v_contact = math.cos(phi) * vx + math.sin(phi) * vy + omega * c[dt_.LEVER]
            s = self._wheel_s[robot, k]
            s[dt_.OMEGA_MOTOR] = s[dt_.OMEGA_WHEEL] = v_contact / c[dt_.RADIUS]
            s[dt_.GAP] = 0.0
        self.space.reindex_shapes_for_body(body)
        self._read()

    def rebuild_robot(self, robot: int, params: RobotParams) -> None:
        """Give robot ``robot`` another body as built (mass, inertia, centre of mass, drives,
        battery, kicker) of the same outline: an ``Arena`` draws a fresh one from the design's
        tolerances at every reset. The robot keeps its pose and comes to rest."""
        old = self.robot_params[robot]
        if robot_outline(params) != robot_outline(old):
            raise ParameterError(f"World.rebuild_robot: robot {robot}'s outline cannot change "
                                 f"(radius, front_offset)")
        x, y, theta = self._pose_raw(robot)
        body = self._robot_bodies[robot]
        body.mass = params.mass
        body.moment = params.inertia
        body.center_of_gravity = params.build.com_offset
        self._wheel_c[robot] = dt_.wheel_constants(params)
        self._robot_c[robot] = dt_.robot_constants(params)
        self._mouth_c[robot] = (params.front_offset, params.mouth_width / 2,
                                params.ball_sensor_range)
        self._kick_speeds[robot] = params.kicker.ball_speeds(params.battery,
                                                             self.params.ball.mass)
        self._recharge_ms[robot] = params.kicker.recharge_time * 1000.0
        robots = list(self.robot_params)
        robots[robot] = params
        self.robot_params = tuple(robots)
        self._wheel_s[robot] = 0.0
        self._robot_s[robot] = 0.0
        self._encoders[robot] = 0
        self.set_robot_pose(robot, x, y, theta)

    def reset_drives(self) -> None:
        """Every drive at rest with its wheel at angle 0 and its encoder at 0, as at power-up
        (an episode starts the same whatever ran before: the roller rows' phase follows
        the wheel's angle). Firmware reading the encoders must start afresh too."""
        self._wheel_s[:] = 0.0
        self._robot_s[:] = 0.0
        self._encoders[:] = 0

    def set_ball(self, x: float, y: float, vx: float = 0.0, vy: float = 0.0) -> None:
        for name, value in (("x", x), ("y", y), ("vx", vx), ("vy", vy)):
            if not math.isfinite(value):
                raise ValueError(f"set_ball: {name} must be finite (got {value!r})")
        self._ball_body.position = (x, y)
        self._ball_body.velocity = (vx, vy)
        self._ball_body.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(self._ball_body)
        self._read()

    def state(self) -> WorldState:
        n = self.n_robots
        b = self._bodies
        cp, cv, cw = (int(v) for v in self._layout[1:])
        poses = self.robot_poses()
        vels = np.array([self.robot_velocity(i) for i in range(n)]).reshape(n, 3)
        radius = self._wheel_c[:, :, dt_.RADIUS]
        return WorldState(
            time_ms=self.time_ms,
            robot_poses=poses,
            robot_velocities=vels,
            ball=np.array([b[n, cp], b[n, cp + 1], b[n, cv], b[n, cv + 1]]),
            wheel_speeds=self._wheel_s[:, :, dt_.OMEGA_WHEEL] * radius,
            motor_speeds=self._wheel_s[:, :, dt_.OMEGA_MOTOR] * radius,
            encoders=self._encoders.copy(),
            motor_currents=self._wheel_s[:, :, dt_.CURRENT].copy(),
            bus_voltages=self._robot_s[:, dt_.BUS_VOLTAGE].copy(),
            ball_seen=np.array([self.ball_sensor(i) for i in range(n)], dtype=bool),
        )
