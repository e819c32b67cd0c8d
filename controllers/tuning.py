"""Online tuning on the robot (Sec. 3.3): read and set any loop's gains, run step tests and
stream their responses back over the command link, with no reflashing."""

import math
from collections import deque

from mypy_extensions import mypyc_attr

from controllers.config import WHEEL_LOOPS, FirmwareConfig
from controllers.pid import Pid
from controllers.tuning_frames import (
    BAD_AMPLITUDE,
    BAD_DURATION,
    BAD_SHAPE,
    BUSY,
    DONE,
    EXCITATION,
    MAX_EXCITATION_DUTY,
    MAX_HOLD_MS,
    MIN_HOLD_MS,
    DutyExcitationStarted,
    DutySample,
    GainsReport,
    GetGains,
    Rejected,
    SetGains,
    StartDutyExcitation,
    StartStepTest,
    StepSample,
    StepTestEnded,
    StepTestStarted,
    TuningReply,
    TuningRequest,
    encode_tuning,
    wheel_signs,
)

MAX_POSITION_STEP = 5.0  # m; a step test of x or y stays within a field's length
MAX_HEADING_STEP = math.pi  # rad; a larger heading step is the same as a smaller one
TX_QUEUE_FRAMES = 256  # replies held for the link; beyond this the oldest are lost


@mypyc_attr(serializable=True)  # pickles without calling __init__
class StepTest:
    """One step test in progress."""

    __slots__ = ("loop", "wheel", "amplitude", "duration_ms", "start_ms", "samples")

    def __init__(self, loop: str, amplitude: float, duration_ms: int) -> None:
        self.loop = loop
        self.wheel = WHEEL_LOOPS.index(loop) if loop in WHEEL_LOOPS else None  # 0..2 or None
        self.amplitude = amplitude
        self.duration_ms = duration_ms
        self.start_ms: int | None = None  # set by the first control period of the test
        self.samples = 0


def prbs_step(state: int) -> int:
    """One shift of the 7-bit Fibonacci LFSR x^7 + x^6 + 1 (period 127 from any state 1-127)."""
    bit = ((state >> 6) ^ (state >> 5)) & 1
    return ((state << 1) | bit) & 0x7F


@mypyc_attr(serializable=True)  # pickles without calling __init__
class DutyExcitation:
    """One open-loop duty excitation in progress (request D): all three wheels, no PIDs."""

    __slots__ = ("loop", "wheel", "signs", "shape", "amplitude", "duration_ms", "on_ms",
                 "hold_ms", "state", "bit_index", "start_ms", "samples", "counts")

    def __init__(self, request: StartDutyExcitation, duration_ms: int, on_ms: int,
                 hold_ms: int) -> None:
        self.loop = EXCITATION
        self.wheel = None  # not a wheel loop's step test
        self.signs = wheel_signs(request.wheels)
        self.shape = request.shape
        self.amplitude = request.amplitude
        self.duration_ms = duration_ms
        self.on_ms = on_ms
        self.hold_ms = hold_ms
        self.state = request.seed
        self.bit_index = 0
        self.start_ms: int | None = None
        self.samples = 0
        self.counts = [0, 0, 0]  # encoder counts since the start

    def duty(self, t_ms: int) -> float:
        """u(t) at ``t_ms`` after the start (before the wheel signs)."""
        if t_ms >= self.on_ms:
            return 0.0
        if self.shape == "step":
            return self.amplitude
        while self.bit_index < t_ms // self.hold_ms:
            self.state = prbs_step(self.state)
            self.bit_index += 1
        return self.amplitude if self.state & 1 else -self.amplitude


@mypyc_attr(serializable=True)  # pickles without calling __init__
class OnlineTuning:
    """Answers tuning requests and queues the replies for the Send Status task.

    The firmware's control tasks drive a running test: they apply its step and report one
    sample per period through ``record``.
    """

    __slots__ = ("_pids", "_config", "_queue", "test", "lost_frames")

    def __init__(self, pids: dict[str, Pid], config: FirmwareConfig) -> None:
        self._pids = pids
        self._config = config
        self._queue: deque[bytes] = deque()
        self.test: StepTest | DutyExcitation | None = None
        self.lost_frames = 0  # replies dropped because the queue was full

    def _reply(self, frame: TuningReply) -> None:
        if len(self._queue) >= TX_QUEUE_FRAMES:
            self._queue.popleft()
            self.lost_frames += 1
        self._queue.append(encode_tuning(frame))

    def handle(self, request: TuningRequest) -> StepTest | DutyExcitation | None:
        """Carry out one request; returns the step test it started, if any."""
        if isinstance(request, GetGains):
            self._reply(GainsReport(request.loop, self._pids[request.loop].gains))
        elif isinstance(request, SetGains):
            self._pids[request.loop].set_gains(request.gains)
            self._reply(GainsReport(request.loop, request.gains))
        elif isinstance(request, StartStepTest):
            return self._start(request)
        elif isinstance(request, StartDutyExcitation):
            return self._start_excitation(request)
        return None

    def _start_excitation(self, request: StartDutyExcitation) -> DutyExcitation | None:
        period_ms = self._config.timing.period_ms
        duration_ms = round(request.duration * 1000.0)
        on_ms = round(request.on * 1000.0)
        hold_ms = round(request.hold * 1000.0)
        if self.test is not None:
            self._reply(Rejected("D", BUSY))
        elif not abs(request.amplitude) <= MAX_EXCITATION_DUTY:
            self._reply(Rejected("D", BAD_AMPLITUDE))
        elif not (period_ms <= duration_ms <= self._config.link.max_step_ms
                  and 0 < on_ms <= duration_ms):
            self._reply(Rejected("D", BAD_DURATION))
        elif request.shape == "prbs" and not (MIN_HOLD_MS <= hold_ms <= MAX_HOLD_MS
                                             and hold_ms % period_ms == 0
                                             and 1 <= request.seed <= 127):
            self._reply(Rejected("D", BAD_SHAPE))
        else:
            self.test = DutyExcitation(request, duration_ms, on_ms, max(hold_ms, period_ms))
            self._reply(DutyExcitationStarted(request.wheels, request.shape, request.amplitude,
                                              duration_ms / 1000.0, period_ms / 1000.0))
            return self.test
        return None

    def excitation_duty(self, now_ms: int) -> tuple[float, int] | None:
        """The running excitation's duty for this control period and its t (ms), or None
        once it has run its duration (it has then ended and sent its end frame)."""
        test = self.test
        if not isinstance(test, DutyExcitation):
            return None
        if test.start_ms is None:
            test.start_ms = now_ms
        t_ms = now_ms - test.start_ms
        if t_ms >= test.duration_ms:
            self.end(DONE)
            return None
        return test.duty(t_ms), t_ms

    def record_excitation(self, t_ms: int, age_ms: int, duty: float,
                          deltas: tuple[int, int, int]) -> None:
        """Report one period of the running excitation: the duty applied at ``t_ms`` and
        the encoder deltas read ``age_ms`` before it. Counts are from the reading before
        the first duty, so the first sample's are 0."""
        test = self.test
        if not isinstance(test, DutyExcitation):
            return
        counts = test.counts
        if test.samples:  # the first sample is the reference reading: counts 0
            counts[0] += deltas[0]
            counts[1] += deltas[1]
            counts[2] += deltas[2]
        self._reply(DutySample(test.samples, t_ms / 1000.0, age_ms / 1000.0, duty,
                               (counts[0], counts[1], counts[2])))
        test.samples += 1

    def _start(self, request: StartStepTest) -> StepTest | None:
        timing = self._config.timing
        limit = (self._config.limits.max_wheel_speed if request.loop in WHEEL_LOOPS
                 else MAX_HEADING_STEP if request.loop == "th" else MAX_POSITION_STEP)
        duration_ms = round(request.duration * 1000.0)
        if self.test is not None:
            self._reply(Rejected("T", BUSY))
        elif abs(request.amplitude) > limit:
            self._reply(Rejected("T", BAD_AMPLITUDE))
        elif not timing.period_ms <= duration_ms <= self._config.link.max_step_ms:
            self._reply(Rejected("T", BAD_DURATION))
        else:
            self.test = StepTest(request.loop, request.amplitude, duration_ms)
            self._reply(StepTestStarted(request.loop, request.amplitude, duration_ms / 1000.0,
                                        timing.period_s))
            return self.test
        return None

    def record(self, now_ms: int, setpoint: float, measurement: float, output: float) -> bool:
        """Report the running test's loop after one control period; False once the test
        has run its duration (it has then ended and sent its end frame)."""
        test = self.test
        if test is None:
            return False
        if test.start_ms is None:
            test.start_ms = now_ms
        t_ms = now_ms - test.start_ms
        if t_ms >= test.duration_ms:
            self.end(DONE)
            return False
        self._reply(StepSample(test.samples, t_ms / 1000.0, setpoint, measurement, output))
        test.samples += 1
        return True

    def end(self, reason: str) -> None:
        """Stop the running test (DONE, or ABORTED when a command takes the robot back)."""
        test = self.test
        if test is not None:
            self.test = None
            self._reply(StepTestEnded(test.loop, test.samples, reason))

    def take_frames(self) -> bytes:
        """Queued replies for this period: as many as the link budget allows, at least one."""
        queue = self._queue
        if not queue:
            return b""
        budget = self._config.link.tuning_bytes_per_period
        out = queue.popleft()
        while queue and len(out) + len(queue[0]) <= budget:
            out += queue.popleft()
        return out

