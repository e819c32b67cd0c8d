"""The team server's side of a tuning experiment on one robot, over its link and nothing else.

:class:`LinkTuningSession` sets gains, runs step tests and Section 4 moves with the robot's
online tuning protocol (Sec. 3.3): it writes tuning frames with ``RobotClient.send_raw``,
reads the replies the client collects (``RobotClient.tuning``) and the status packets, and
measures moves on the vision frames a team server receives. It never touches the robot's
firmware, so the same code can tune a real robot over serial: give it a client on a
serial transport, a function that lets time pass, and the vision feed.

What is measured where:

- **Step responses** (wheel speed, heading): the robot's own samples, as it streams them
  (set point, its measurement, its PID output), one per 20 ms period.
- **Moves**: ordinary command packets, as the paper's Section 4 test sent them, measured
  on the vision frames placed at their capture time, so the lag is compensated as the
  paper did with SSL-Vision (Sec. 4); times count from when the team server sent the
  command, heading errors from the commanded heading.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from controllers.config import WHEEL_LOOPS
from controllers.pid import PidGains
from controllers.tuning_client import StepResponse
from teamserver.client import RobotClient
from teamserver.tuning_features import REACH_RADIUS, MoveOutcome

PERIOD_MS = 20  # ms; the firmware's control period, one step-test sample each (Sec. 3)
REPLY_TIMEOUT_MS = 200  # ms; ours: several link round trips (8–12 ms each way + a period)
RETRIES = 3  # requests resent before giving up (a lossy link may drop a frame)
MAX_VISION_LATENCY_MS = 1000  # ms; the paper's worst vision lag (Sec. 3.2)
# rad; smaller heading changes are not worth a step test: the status packet reports the
# heading in whole degrees
MIN_TURN = math.radians(1.5)
HEADING_WINDOW_MS = 100  # ms either side: a move's heading is averaged over 0.2 s of frames
CORRECTION_S = 0.5  # s; a heading correction's step test
MAX_TURN = math.radians(150.0)  # rad; larger turns go in two halves
SETTLED_RADIUS = 0.01  # m; a move starts from where vision sees the robot this close to it
SETTLED_HEADING = math.radians(2.0)  # rad; and facing its way this closely


class TuningLinkError(RuntimeError):
    """The robot did not answer a tuning request as the protocol says it must."""


class LinkTuningSession:
    """Tune one robot through its link.

    Args:
        client: the team server's client of the robot (its transport is the link).
        advance_ms: lets ``ms`` of time pass (the simulator steps; on a real robot, sleep
            while the client's link is serviced).
        now_ms: the team server's clock, ms.
    Call :meth:`on_vision` with every vision frame's capture time and this robot's pose
    (``for_arena`` wires it to an arena's frame listeners).
    """

    def __init__(self, client: RobotClient, advance_ms: Callable[[int], None],
                 now_ms: Callable[[], int]) -> None:
        self.client = client
        self._advance = advance_ms
        self._now = now_ms
        self.vision: list[tuple[int, tuple[float, float, float]]] = []  # (capture ms, pose)
        self._dropped = 0  # frames trimmed off the front of ``vision``
        self.frames_sent = 0  # tuning frames written on the link
        self._detach: Callable[[], None] | None = None

    @classmethod
    def for_arena(cls, arena, robot: int = 0) -> LinkTuningSession:
        """A session on robot ``robot`` of a ``ubot_env.arena.Arena``: its client, its clock,
        its vision feed. Call :meth:`close` to stop listening to the arena's frames."""
        session = cls(arena.clients[robot], arena.run_ms, lambda: arena.time_ms)

        def listen(frame) -> None:
            pose = frame.robots[robot]
            if pose is not None:
                session.on_vision(frame.capture_ms, pose)

        arena.frame_listeners.append(listen)
        session._detach = lambda: arena.frame_listeners.remove(listen)
        return session

    def close(self) -> None:
        if self._detach is not None:
            self._detach()
            self._detach = None

    def on_vision(self, capture_ms: int, pose: tuple[float, float, float]) -> None:
        self.vision.append((capture_ms, pose))
        if len(self.vision) > 4096:  # keep the last half minute or more (60 fps at most)
            del self.vision[:2048]
            self._dropped += 2048

    @property
    def frames_seen(self) -> int:
        """Vision frames received so far: a mark for :meth:`frames_since`."""
        return self._dropped + len(self.vision)

    def frames_since(self, mark: int) -> list[tuple[int, tuple[float, float, float]]]:
        """The frames received since ``frames_seen`` was ``mark`` (a move's worth at most:
        older ones may have been trimmed)."""
        return self.vision[max(0, mark - self._dropped):]

    # --- the protocol ---------------------------------------------------------------------
    def _send(self, frame: bytes) -> None:
        self.client.send_raw(frame)
        self.frames_sent += 1

    def _wait_for(self, done: Callable[[], bool], timeout_ms: int) -> bool:
        end = self._now() + timeout_ms
        while not done():
            if self._now() >= end:
                return False
            self._advance(PERIOD_MS)
        return True

    def set_gains(self, loop: str, gains: PidGains) -> None:
        """Send the gains and wait until the robot reports them back (``S`` → ``K``)."""
        tuning = self.client.tuning
        for _ in range(RETRIES):
            tuning.gains.pop(loop, None)
            self._send(tuning.set_gains(loop, gains))
            if self._wait_for(lambda: tuning.gains.get(loop) == gains, REPLY_TIMEOUT_MS):
                return
        raise TuningLinkError(f"loop {loop}: the robot did not confirm the new gains")

    def read_gains(self, loop: str) -> PidGains:
        """The gains the robot runs loop ``loop`` with (``G`` → ``K``)."""
        tuning = self.client.tuning
        for _ in range(RETRIES):
            tuning.gains.pop(loop, None)
            self._send(tuning.get_gains(loop))
            if self._wait_for(lambda: loop in tuning.gains, REPLY_TIMEOUT_MS):
                return tuning.gains[loop]
        raise TuningLinkError(f"loop {loop}: the robot did not report its gains")

    def start_step_test(self, loop: str, amplitude: float, duration: float) -> None:
        """Send ``T`` and wait for the robot's ``B``; the target is dropped first, since a
        command with a target aborts a step test."""
        tuning = self.client.tuning
        self.client.clear_target()
        before, rejected = tuning.response, len(tuning.rejections)
        for _ in range(RETRIES):
            self._send(tuning.start_step_test(loop, amplitude, duration))
            if self._wait_for(lambda: tuning.response is not before
                              or len(tuning.rejections) > rejected, REPLY_TIMEOUT_MS):
                break
        else:
            raise TuningLinkError(f"loop {loop}: the robot did not start the step test")
        if tuning.response is before:
            raise TuningLinkError(f"loop {loop}: step test refused: {tuning.rejections[-1]}")

    def wait_for_test_end(self, duration: float) -> StepResponse | None:
        """Wait until the running test's end frame arrives; its response if complete."""
        response = self.client.tuning.response
        if response is None:
            return None
        self._wait_for(lambda: response.complete,
                       int(duration * 1000) + REPLY_TIMEOUT_MS + PERIOD_MS)
        return response if response.complete and response.lost_samples == 0 else None

    def step_test(self, loop: str, amplitude: float, duration: float) -> StepResponse:
        """Run a step test to its end and return the response the robot streamed back."""
        self.start_step_test(loop, amplitude, duration)
        response = self.wait_for_test_end(duration)
        if response is None:
            raise TuningLinkError(f"step test on {loop} did not complete: "
                                  f"{self.client.tuning.rejections or 'samples lost'}")
        return response

    # --- experiments built from it ----------------------------------------------------
    def fused_pose(self) -> tuple[float, float, float]:
        """The robot's own pose estimate, from its latest status packet (m, m, rad)."""
        status = self.client.status
        if status is None:
            raise TuningLinkError("no status packet from the robot yet")
        return status.x, status.y, status.theta

    def hold(self, ms: int) -> None:
        """Let the robot hold its target for ``ms``."""
        self._advance(ms)

    def go_to(self, pose: tuple[float, float, float], hold_ms: int) -> None:
        """Command the robot to ``pose`` (an ordinary command packet) and hold there."""
        self.client.set_target(*pose)
        self.hold(hold_ms)

    def turn_to(self, heading: float, duration: float, settle_ms: int = MAX_VISION_LATENCY_MS,
                corrections: int = 2) -> StepResponse | None:
        """Turn on the spot to ``heading`` (rad) with a heading step test lasting
        ``duration`` s, then hold ``settle_ms``. Returns the turn's response (None if the
        robot already faced that way).

        A move's step test holds whatever heading the robot believes in when it starts, and
        with late vision that belief can still move after the turn (a frame up to a second
        old corrects the pose). So the robot holds until the latest frames are in, and up
        to ``corrections`` short steps put the heading right, each followed by a hold."""
        first = None
        for attempt in range(2 + corrections):
            amplitude = math.remainder(heading - self.fused_pose()[2], 2 * math.pi)
            if abs(amplitude) < MIN_TURN:
                if attempt == 0:
                    self.hold(int(duration * 1000))
                break
            if abs(amplitude) > MAX_TURN:
                # Near ±180° the loop's wrapped error may pick either way round, and the
                # samples would show a jump of a whole turn: go half way first.
                amplitude /= 2
            response = self.step_test("th", amplitude, duration if abs(amplitude) > 10 * MIN_TURN
                                      else CORRECTION_S)
            first = response if first is None else first
            self.hold(settle_ms)
        return first

    def drive_to(self, pose: tuple[float, float, float], settle_ms: int,
                 timeout_ms: int = 6000) -> None:
        """Command the robot to ``pose`` and hold ``settle_ms`` once vision (by capture
        time) sees it there: within ``SETTLED_RADIUS`` and ``SETTLED_HEADING``, or after
        ``timeout_ms`` in any case."""
        self.client.set_target(*pose)
        start_ms, seen, there = self._now(), self.frames_seen, None
        while there is None and self._now() < start_ms + timeout_ms:
            self._advance(PERIOD_MS)
            for capture_ms, (x, y, theta) in self.frames_since(seen):
                if (capture_ms >= start_ms
                        and math.hypot(x - pose[0], y - pose[1]) <= SETTLED_RADIUS
                        and abs(math.remainder(theta - pose[2], 2 * math.pi))
                        <= SETTLED_HEADING):
                    there = capture_ms
                    break
            seen = self.frames_seen
        self.hold(settle_ms)

    def move(self, goal: tuple[float, float, float], timeout: float,
             wait: float) -> MoveOutcome:
        """A Section 4 move: command ``goal`` (x, y, heading) with an ordinary command
        packet, as the paper's test did, and measure it on vision frames by capture time.

        The time to within 50 mm of the goal, counted from when the command was sent; the
        heading error then and the worst heading deviation until the measurement ends, both
        from the commanded heading (the paper's figures); the overshoot past the goal along
        the move; the distance to the goal ``wait`` s after getting there. ``timeout`` (s)
        is how long the move may take.
        """
        x0, y0, _ = self.fused_pose()
        heading = goal[2]
        start_ms = self._now()
        first = self.frames_seen
        self.client.set_target(*goal)
        timeout_ms, wait_ms = int(timeout * 1000), int(wait * 1000)
        reached_ms: int | None = None
        seen = first
        while True:
            for capture_ms, (x, y, _) in self.frames_since(seen):
                if (reached_ms is None and capture_ms >= start_ms
                        and math.hypot(x - goal[0], y - goal[1]) <= REACH_RADIUS):
                    reached_ms = capture_ms
            seen = self.frames_seen
            newest = self.vision[-1][0] if self.vision else -1
            if newest >= (reached_ms + wait_ms if reached_ms is not None
                          else start_ms + timeout_ms):
                break
            if self._now() >= start_ms + timeout_ms + wait_ms + MAX_VISION_LATENCY_MS:
                break  # the camera lost the robot
            self._advance(PERIOD_MS)
        frames = [(c, p) for c, p in self.frames_since(first) if c >= start_ms]
        if not frames:
            raise TuningLinkError("no vision frame of the robot during the move")
        capture = np.array([c for c, _ in frames])
        poses = np.array([p for _, p in frames])
        # Heading error, signed, averaged over the frames within HEADING_WINDOW_MS: one
        # frame's heading noise (1° in the lab) is as large as the paper's figures.
        off = np.remainder(poses[:, 2] - heading + np.pi, 2 * np.pi) - np.pi
        near = np.abs(capture[:, None] - capture[None, :]) <= HEADING_WINDOW_MS
        smooth = np.abs(near @ off / near.sum(axis=1))
        at = int(np.searchsorted(capture, reached_ms)) if reached_ms is not None else -1
        direction = np.array([goal[0] - x0, goal[1] - y0])
        length = float(np.hypot(*direction))
        along = (poses[:, :2] - np.array(goal[:2])) @ (direction / max(length, 1e-9))
        return MoveOutcome(
            distance=length,
            time=(reached_ms - start_ms) / 1000 if reached_ms is not None else None,
            heading_error=float(smooth[at]), heading_deviation=float(smooth.max()),
            overshoot=max(0.0, float(along.max())),
            error_after_wait=float(math.hypot(poses[-1, 0] - goal[0], poses[-1, 1] - goal[1])))

    def wheel_steps(self, amplitudes: tuple[float, ...], duration: float,
                    rest_ms: int) -> list[StepResponse]:
        """A step test of every wheel loop at each amplitude (m/s), ``rest_ms`` apart."""
        out = []
        for loop in WHEEL_LOOPS:
            for amplitude in amplitudes:
                out.append(self.step_test(loop, amplitude, duration))
                self.hold(rest_ms)
        return out
