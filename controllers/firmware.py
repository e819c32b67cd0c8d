"""The U-bot's firmware (Sec. 3): one instance per robot, reaching hardware only via a HAL.

Every ``tick()`` the cooperative scheduler runs the tasks due; the paper's eight tasks each
run once per 20 ms period in the paper's order, by default one per 2 ms tick
(``Timing.task_offsets``; docs/firmware.md says why):

    tick 0  wheel speed measurement     encoders -> wheel speeds and travel
    tick 1  position dead reckoning     travel -> odometry pose, logged; fused pose
    tick 2  process command             received frames -> target, vision frames, ball command
    tick 3  position error correction   vision frames -> correction of the fused pose
    tick 4  position control            fused pose, target -> wheel set points
    tick 5  wheel speed control         set points, wheel speeds -> motor duties
    tick 6  ball handling               ball sensor -> dribbler, kicker
    tick 7  send status                 status packet (+ tuning replies) -> link

Besides the table, the UART's receive interrupt runs at every tick (in ``tick``): it drains
the link and stamps each frame with its arrival, which the fusion needs to place vision.
"""

from dataclasses import dataclass
from typing import Final

from mypy_extensions import mypyc_attr

from controllers.ball import BallHandler
from controllers.config import TASK_NAMES, WHEEL_LOOPS, FirmwareConfig
from controllers.fusion import VisionDelayLog
from controllers.hal import Hal, native_hal
from controllers.kinematics import wrap_angle
from controllers.link import FrameParser, RobotFrame
from controllers.motion import PositionController
from controllers.odometry import DeadReckoning, WheelSpeedMeter
from controllers.packets import (
    KICK_NONE,
    MAX_MM,
    VALID_BALL,
    VALID_TARGET,
    VALID_VISION,
    CommandPacket,
    PacketError,
    encode_status_fields,
)
from controllers.pid import Pid, PidGains
from controllers.scheduler import Scheduler, Task
from controllers.tuning import DutyExcitation, OnlineTuning, StepTest
from controllers.tuning_frames import ABORTED, TuningRequest

_MAX_M: Final = MAX_MM / 1000.0  # the status packet's reach; the field is far smaller


def _sendable(metres: float) -> float:
    """Saturate a position to what a status packet can carry (never raise in firmware)."""
    return _MAX_M if metres > _MAX_M else -_MAX_M if metres < -_MAX_M else metres


def _duty(value: float) -> float:
    """Saturate a duty to the HAL's [-1, 1]; NaN (overflowed arithmetic) stops the motor."""
    if value != value:
        return 0.0
    return 1.0 if value > 1.0 else -1.0 if value < -1.0 else value


@mypyc_attr(serializable=True)  # pickles without calling __init__
@dataclass(frozen=True)
class FirmwareCounters:
    """A snapshot of what the firmware has counted since boot."""

    frames_ok: dict[str, int]  # decoded frames by kind: command, tuning
    frames_dropped: dict[str, int]  # dropped frames by "kind/reason"
    junk_bytes: int  # link bytes outside any frame
    overruns: int  # scheduler calls that found whole ticks already past
    missed_ticks: int  # ticks those overruns skipped
    vision_applied: int
    vision_ignored: dict[str, int]  # by reason: too_old, repeat, out_of_order
    tuning_frames_lost: int  # tuning replies dropped from a full transmit queue
    watchdog_trips: int = 0  # times the command watchdog stopped the motors


@mypyc_attr(serializable=True)  # pickles without calling __init__
class Firmware:
    """One robot's program: scheduler, estimators, controllers, link, ball handling."""

    __slots__ = (
        "_hal", "_config", "_period_s", "_age_offset_ms", "_scheduler", "_meter", "_odometry",
        "_log", "_position", "_wheel_pids", "_pids", "_ball", "_parser", "_tuning",
        "_pending_vision", "_inbox", "_x", "_y",
        "_theta", "_target_x", "_target_y", "_target_theta", "_commanded", "_target_commanded",
        "_sp1", "_sp2", "_sp3", "_duties", "_position_ms", "_wheel_ms", "_watchdog_ms",
        "_last_command_ms", "_stopped", "_watchdog_trips", "_reckoned_ms",
    )

    def __init__(self, hal: Hal, config: FirmwareConfig | None = None) -> None:
        cfg = FirmwareConfig() if config is None else config
        # Called natively when compiled (SimHal is a NativeHal; any other Hal is wrapped).
        self._hal = native_hal(hal)
        self._config = cfg
        self._period_s = cfg.timing.period_s
        self._age_offset_ms = cfg.fusion.age_offset_ms
        x0, y0, theta0 = cfg.initial_pose
        gains = cfg.gains
        self._meter = WheelSpeedMeter(cfg.geometry.metres_per_count)
        self._odometry = DeadReckoning(cfg.geometry.wheel_base, x0, y0, theta0)
        self._log = VisionDelayLog(cfg.log_capacity, cfg.fusion.repeat_window_ms)
        self._log.record(0, x0, y0, theta0)
        self._position = PositionController(gains.x, gains.y, gains.th, cfg.limits,
                                            cfg.geometry.wheel_base)
        self._wheel_pids = (Pid(gains.w1), Pid(gains.w2), Pid(gains.w3))
        self._pids: dict[str, Pid] = {
            **dict(zip(WHEEL_LOOPS, self._wheel_pids, strict=True)),
            "x": self._position.x_pid, "y": self._position.y_pid, "th": self._position.theta_pid,
        }
        self._ball = BallHandler()
        self._parser = FrameParser.for_robot()
        self._tuning = OnlineTuning(self._pids, cfg)
        self._pending_vision: list[tuple[int, float, float, float]] = []
        self._inbox: list[tuple[int, RobotFrame]] = []  # (arrival ms, frame) until Process Command
        self._x, self._y, self._theta = x0, y0, wrap_angle(theta0)  # fused pose
        # With no command the robot holds its boot pose.
        self._target_x, self._target_y, self._target_theta = x0, y0, theta0
        self._commanded = (x0, y0, theta0)  # last commanded pose, for the status packet
        self._target_commanded = False  # until then the robot holds wherever it finds itself
        self._sp1 = self._sp2 = self._sp3 = 0.0  # wheel set points, m/s
        self._duties = (0.0, 0.0, 0.0)
        self._position_ms = self._wheel_ms = -1  # last run of each control task
        self._reckoned_ms = 0  # when the encoders behind the pose were read
        # Command watchdog (off by default, as in the paper): counts from boot.
        self._watchdog_ms = cfg.link.watchdog_ms
        self._last_command_ms = 0  # arrival of the last command packet
        self._stopped = False  # the watchdog has stopped the motors
        self._watchdog_trips = 0
        self._scheduler = Scheduler(self._task_table(), cfg.timing.tick_ms)

    def _task_table(self) -> tuple[Task, ...]:
        """Sec. 3: the eight tasks in the paper's order, each once per period."""
        runs = (
            self._measure_wheel_speeds,
            self._dead_reckon,
            self._process_command,
            self._correct_position,
            self._control_position,
            self._control_wheel_speeds,
            self._handle_ball,
            self._send_status,
        )
        timing = self._config.timing
        return tuple(Task(name, timing.period_ticks, offset, run) for name, offset, run
                     in zip(TASK_NAMES, timing.task_offsets, runs, strict=True))

    # --- the scheduler's entry point ------------------------------------------------------

    def tick(self) -> None:
        """Call once per scheduler tick (every config.timing.tick_ms of the HAL clock).

        Before the scheduler runs the tick's tasks, the UART's receive interrupt drains
        the link: frames are stamped with the tick they arrived at, so a vision age is
        counted from its packet's arrival, not from when the Process Command task gets to
        it (up to a period later)."""
        hal = self._hal
        data = hal.link_read()
        if data:
            self._receive(data)
        self._scheduler.tick(hal.millis())

    # --- read-only views ------------------------------------------------------------------

    @property
    def config(self) -> FirmwareConfig:
        return self._config

    @property
    def tasks(self) -> tuple[Task, ...]:
        return self._scheduler.tasks

    @property
    def pose(self) -> tuple[float, float, float]:
        """Fused pose (m, m, rad in [-pi, pi))."""
        return (self._x, self._y, self._theta)

    @property
    def dead_reckoned_pose(self) -> tuple[float, float, float]:
        """Odometry alone, never corrected by vision: shows the drift."""
        return self._odometry.pose

    @property
    def pose_time_ms(self) -> int:
        """When (this robot's clock, ms) the encoders were read that ``pose`` and
        ``dead_reckoned_pose`` are reckoned from: up to a period before now."""
        return self._reckoned_ms

    @property
    def target(self) -> tuple[float, float, float]:
        """The pose the position loops drive to (m, m, rad)."""
        return (self._target_x, self._target_y, self._target_theta)

    @property
    def wheel_speeds(self) -> tuple[float, float, float]:
        """Measured wheel rim speeds (m/s)."""
        m = self._meter
        return (m.v1, m.v2, m.v3)

    @property
    def wheel_setpoints(self) -> tuple[float, float, float]:
        return (self._sp1, self._sp2, self._sp3)

    @property
    def motor_duties(self) -> tuple[float, float, float]:
        return self._duties

    @property
    def motors_stopped(self) -> bool:
        """Whether the command watchdog holds the motors stopped (no command for
        ``config.link.watchdog_ms``); the next command packet releases them."""
        return self._stopped

    @property
    def step_test_running(self) -> bool:
        return self._tuning.test is not None

    def gains(self, loop: str) -> PidGains:
        """The gains loop (w1, w2, w3, x, y, th) runs with now, online tuning included."""
        return self._pids[loop].gains

    @property
    def counters(self) -> FirmwareCounters:
        parser = self._parser
        return FirmwareCounters(
            frames_ok=dict(parser.ok),
            frames_dropped=dict(parser.dropped),
            junk_bytes=parser.junk_bytes,
            overruns=self._scheduler.overruns,
            missed_ticks=self._scheduler.missed_ticks,
            vision_applied=self._log.applied,
            vision_ignored=dict(self._log.ignored),
            tuning_frames_lost=self._tuning.lost_frames,
            watchdog_trips=self._watchdog_trips,
        )

    # --- the eight tasks ------------------------------------------------------------------

    def _measure_wheel_speeds(self) -> None:
        self._meter.measure(self._hal.read_encoders(), self._scheduler.now_ms)

    def _dead_reckon(self) -> None:
        odometry = self._odometry
        odometry.advance(*self._meter.take_travel())
        x, y, theta = odometry.x, odometry.y, odometry.theta
        self._reckoned_ms = self._meter.measured_ms
        self._log.record(self._reckoned_ms, x, y, theta)
        self._x, self._y, self._theta = self._log.corrected(x, y, theta)

    def _receive(self, data: bytes) -> None:
        now = self._scheduler.next_ms
        inbox = self._inbox
        for frame in self._parser.feed(data):
            inbox.append((now, frame))

    def _process_command(self) -> None:
        inbox = self._inbox
        if inbox:
            for arrived_ms, frame in inbox:
                if isinstance(frame, CommandPacket):
                    self._apply_command(frame, arrived_ms)
                else:
                    self._handle_tuning_request(frame)
            inbox.clear()
        if self._watchdog_ms is not None and not self._stopped:
            if self._scheduler.now_ms - self._last_command_ms >= self._watchdog_ms:
                self._stop_motors()

    def _stop_motors(self) -> None:
        """The command watchdog ran out: stop everything that moves until the next command.
        The robot is to stay where it stops, so the target becomes the fused pose."""
        self._stopped = True
        self._watchdog_trips += 1
        self._tuning.end(ABORTED)
        self._ball.command(0, KICK_NONE, 0)
        self._target_x, self._target_y, self._target_theta = self._x, self._y, self._theta
        self._sp1 = self._sp2 = self._sp3 = 0.0
        self._reset_loops()

    def _reset_loops(self) -> None:
        self._position.reset()
        for pid in self._wheel_pids:
            pid.reset()

    def _apply_command(self, cmd: CommandPacket, arrived_ms: int) -> None:
        """Paper: a new command overwrites the one in progress; the validity bits say
        which parts to use (a vision-only command still feeds the fusion)."""
        self._last_command_ms = arrived_ms
        if self._stopped:
            # A command again after the watchdog stopped the motors: start from rest, held
            # where the robot came to a stop unless this command says otherwise.
            self._stopped = False
            self._target_x, self._target_y, self._target_theta = self._x, self._y, self._theta
            self._reset_loops()
        validity: int = cmd.validity  # typed: the packet's fields are Any (packet_types)
        if validity & VALID_TARGET:
            test = self._tuning.test
            if test is not None:  # the team server takes the robot back
                self._tuning.end(ABORTED)
                if test.wheel is not None or isinstance(test, DutyExcitation):
                    self._position.reset()
                    for pid in self._wheel_pids:
                        pid.reset()
            self._target_x = cmd.target_x
            self._target_y = cmd.target_y
            self._target_theta = cmd.target_theta
            self._commanded = (cmd.target_x, cmd.target_y, cmd.target_theta)
            self._target_commanded = True
        if validity & VALID_VISION:
            # Sec. 3.2: the frame was captured its age before the packet arrived.
            age: float = cmd.vision_age
            capture_ms = arrived_ms - round(age * 1000.0) - self._age_offset_ms
            self._pending_vision.append((capture_ms, cmd.vision_x, cmd.vision_y,
                                         cmd.vision_theta))
        if validity & VALID_BALL:
            self._ball.command(cmd.kick_force, cmd.kick_command, cmd.dribbler)

    def _correct_position(self) -> None:
        pending = self._pending_vision
        if not pending:
            return  # no vision: dead reckoning carries on under the last correction
        log = self._log
        first_fix = not log.initialised
        applied = log.applied
        for capture_ms, x, y, theta in pending:
            log.fuse(capture_ms, x, y, theta)
        pending.clear()
        if log.applied == applied:
            # All ignored: the correction, and so the fused pose, is what Dead Reckoning
            # left (it recomputes the fused pose whenever odometry moves).
            return
        odometry = self._odometry
        x, y, theta = log.corrected(odometry.x, odometry.y, odometry.theta)
        self._position.pose_jumped(x - self._x, y - self._y, wrap_angle(theta - self._theta))
        self._x, self._y, self._theta = x, y, theta
        if first_fix and log.initialised and not self._target_commanded:
            # The boot pose was a guess: hold where vision says the robot is, not there.
            self._target_x, self._target_y, self._target_theta = self._x, self._y, self._theta

    def _control_position(self) -> None:
        now = self._scheduler.now_ms
        dt = (now - self._position_ms) * 0.001 if self._position_ms >= 0 else self._period_s
        self._position_ms = now
        if self._stopped:
            return  # set points stay 0
        test = self._tuning.test
        if isinstance(test, DutyExcitation):
            # Duty excitation: position and wheel loops are suspended, the duty is open loop.
            self._sp1 = self._sp2 = self._sp3 = 0.0
            return
        if test is not None and test.wheel is not None:
            # Wheel step test: the position loops are suspended, one wheel takes the step.
            self._sp1, self._sp2, self._sp3 = (test.amplitude if i == test.wheel else 0.0
                                               for i in range(3))
            return
        self._sp1, self._sp2, self._sp3 = self._position.update(
            self._target_x, self._target_y, self._target_theta,
            self._x, self._y, self._theta, dt)
        if test is not None:
            self._record_position_step(test, now)

    def _control_wheel_speeds(self) -> None:
        now = self._scheduler.now_ms
        dt = (now - self._wheel_ms) * 0.001 if self._wheel_ms >= 0 else self._period_s
        self._wheel_ms = now
        if self._stopped:
            self._duties = (0.0, 0.0, 0.0)
            self._hal.set_motor_duties(0.0, 0.0, 0.0)
            return
        m = self._meter
        if isinstance(self._tuning.test, DutyExcitation):
            self._run_excitation(now)
            return
        pid1, pid2, pid3 = self._wheel_pids
        d1 = pid1.update(self._sp1, m.v1, dt)
        d2 = pid2.update(self._sp2, m.v2, dt)
        d3 = pid3.update(self._sp3, m.v3, dt)
        if not (-1.0 <= d1 <= 1.0 and -1.0 <= d2 <= 1.0 and -1.0 <= d3 <= 1.0):
            # Online tuning may set a wheel loop's output limit above 1, or gains so large
            # that the arithmetic overflows; the HAL takes duties in [-1, 1] (found by
            # fuzzing: a well-formed !S frame gave duty 2.0).
            d1, d2, d3 = _duty(d1), _duty(d2), _duty(d3)
        duties = self._duties = (d1, d2, d3)
        self._hal.set_motor_duties(d1, d2, d3)
        test = self._tuning.test
        if test is not None and test.wheel is not None:
            wheel = test.wheel
            speed = (m.v1, m.v2, m.v3)[wheel]
            if not self._tuning.record(now, test.amplitude, speed, duties[wheel]):
                self._resume_position_control()

    def _run_excitation(self, now: int) -> None:
        """One period of a duty excitation: its duty on the wheels, open loop, and a sample
        of the encoders (docs/protocol.md, request D)."""
        tuning = self._tuning
        test = tuning.test
        step = tuning.excitation_duty(now)
        if step is None or not isinstance(test, DutyExcitation):
            self._duties = (0.0, 0.0, 0.0)
            self._hal.set_motor_duties(0.0, 0.0, 0.0)
            self._resume_position_control()
            for pid in self._wheel_pids:
                pid.reset()
            return
        u, t_ms = step
        s1, s2, s3 = test.signs
        duties = self._duties = (_duty(s1 * u), _duty(s2 * u), _duty(s3 * u))
        self._hal.set_motor_duties(*duties)
        tuning.record_excitation(t_ms, now - self._meter.measured_ms, u, self._meter.deltas)

    def _handle_ball(self) -> None:
        self._ball.run(self._hal)

    def _send_status(self) -> None:
        ball = self._ball
        tx, ty, ttheta = self._commanded
        x, y = self._x, self._y
        try:
            data = encode_status_fields(tx, ty, ttheta, x, y, self._theta, ball.kick_force,
                                        ball.kick_command, ball.possession, ball.dribbler)
        except PacketError:  # a pose beyond the packet's +-9.999 m: saturate, never crash
            data = encode_status_fields(_sendable(tx), _sendable(ty), ttheta, _sendable(x),
                                        _sendable(y), self._theta, ball.kick_force,
                                        ball.kick_command, ball.possession, ball.dribbler)
        self._hal.link_write(data + self._tuning.take_frames())

    # --- online tuning (Sec. 3.3) ---------------------------------------------------------

    def _handle_tuning_request(self, request: TuningRequest) -> None:
        test = self._tuning.handle(request)
        if test is None or test.wheel is not None or isinstance(test, DutyExcitation):
            return
        # Position step: the target jumps by the amplitude along one axis from here.
        self._target_x, self._target_y, self._target_theta = self._x, self._y, self._theta
        if test.loop == "x":
            self._target_x += test.amplitude
        elif test.loop == "y":
            self._target_y += test.amplitude
        else:
            self._target_theta += test.amplitude

    def _record_position_step(self, test: StepTest, now: int) -> None:
        position = self._position
        if test.loop == "x":
            sample = (self._target_x, self._x, position.x_pid.output)
        elif test.loop == "y":
            sample = (self._target_y, self._y, position.y_pid.output)
        else:
            # Heading measured as the set point minus the wrapped error: no jump at +-pi.
            setpoint = self._target_theta
            sample = (setpoint, setpoint - wrap_angle(setpoint - self._theta),
                      position.theta_pid.output)
        self._tuning.record(now, *sample)

    def _resume_position_control(self) -> None:
        """After a wheel step the robot is somewhere new: hold there, position loops fresh."""
        self._target_x, self._target_y, self._target_theta = self._x, self._y, self._theta
        self._position.reset()
