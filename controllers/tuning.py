"""Online tuning on the robot (Sec. 3.3): read and set any loop's gains, run step tests and
stream their responses back over the command link, with no reflashing."""

import math
from collections import deque

from controllers.config import WHEEL_LOOPS, FirmwareConfig
from controllers.pid import Pid
from controllers.tuning_frames import (
    BAD_AMPLITUDE,
    BAD_DURATION,
    BUSY,
    DONE,
    GainsReport,
    GetGains,
    Rejected,
    SetGains,
    StartStepTest,
    StepSample,
    StepTestEnded,
    StepTestStarted,
    TuningReply,
    TuningRequest,
    encode_tuning,
)

MAX_POSITION_STEP = 5.0  # m; a step test of x or y stays within a field's length
MAX_HEADING_STEP = math.pi  # rad; a larger heading step is the same as a smaller one
TX_QUEUE_FRAMES = 256  # replies held for the link; beyond this the oldest are lost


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
        self.test: StepTest | None = None
        self.lost_frames = 0  # replies dropped because the queue was full

    def _reply(self, frame: TuningReply) -> None:
        if len(self._queue) >= TX_QUEUE_FRAMES:
            self._queue.popleft()
            self.lost_frames += 1
        self._queue.append(encode_tuning(frame))

    def handle(self, request: TuningRequest) -> StepTest | None:
        """Carry out one request; returns the step test it started, if any."""
        if isinstance(request, GetGains):
            self._reply(GainsReport(request.loop, self._pids[request.loop].gains))
        elif isinstance(request, SetGains):
            self._pids[request.loop].set_gains(request.gains)
            self._reply(GainsReport(request.loop, request.gains))
        elif isinstance(request, StartStepTest):
            return self._start(request)
        return None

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

