"""One robot on real I/O, for tools that drive it step by step: the PID tuner, test moves.

:class:`FieldRobot` holds a ``RobotClient`` on a transport (a serial port), the vision feed
and the clock, and lets time pass with :meth:`FieldRobot.advance_ms` while it services the
link and the feed, as ``Arena.run_ms`` does in the simulator. So the tuning session of
``teamserver.tuning_session`` runs on a real robot unchanged::

    robot = FieldRobot(SerialTransport("/dev/rfcomm0"), receiver, ScaledClock())
    session = robot.tuning_session()
    response = session.step_test("w1", 0.8, 1.0)
"""

from __future__ import annotations

from collections.abc import Callable

from fieldlink.clock import ScaledClock
from fieldlink.field_team import VisionSource, default_link_latency_ms
from teamserver.client import RobotClient, Transport
from teamserver.tuning_session import LinkTuningSession
from teamserver.vision import VisionFrame


class FieldRobot:
    """One robot: its client, the vision feed (``index``: its place in the frames), the clock.

    ``frame_listeners`` are called with every frame as it comes in.
    """

    def __init__(self, transport: Transport, vision: VisionSource, clock: ScaledClock,
                 index: int = 0, command_rate: int = 60, link_latency_ms: int | None = None,
                 poll_ms: int = 2) -> None:
        latency = default_link_latency_ms() if link_latency_ms is None else link_latency_ms
        self.client = RobotClient(index, transport, command_rate, link_latency_ms=latency)
        self.client.reset(clock.now_ms())
        self.vision = vision
        self.clock = clock
        self.index = index
        self.poll_ms = poll_ms
        self.frame_listeners: list[Callable[[VisionFrame], None]] = []
        self.frames = 0

    def now_ms(self) -> int:
        return self.clock.now_ms()

    def service(self) -> None:
        """Take in the frames that have arrived; read the link, send a command if due."""
        for frame in self.vision.poll():
            self.frames += 1
            self.client.on_vision(frame.capture_ms, frame.robots[self.index])
            for listener in self.frame_listeners:
                listener(frame)
        self.client.update(self.clock.now_ms())

    def advance_ms(self, ms: int) -> None:
        """Let ``ms`` pass on the clock, servicing everything every ``poll_ms``."""
        end = self.clock.now_ms() + ms
        while True:
            self.service()
            now = self.clock.now_ms()
            if now >= end:
                return
            self.clock.sleep_until(min(end, now + self.poll_ms))

    def wait_ready(self, timeout_ms: int) -> bool:
        """Service until a status packet and a vision frame of this robot have come in."""
        end = self.clock.now_ms() + timeout_ms
        while self.client.status is None or self.client.vision is None:
            if self.clock.now_ms() >= end:
                return False
            self.advance_ms(self.poll_ms)
        return True

    def tuning_session(self) -> LinkTuningSession:
        """A ``LinkTuningSession`` on this robot, fed with its vision detections."""
        session = LinkTuningSession(self.client, self.advance_ms, self.now_ms)

        def listen(frame: VisionFrame) -> None:
            pose = frame.robots[self.index]
            if pose is not None:
                session.on_vision(frame.capture_ms, pose)

        self.frame_listeners.append(listen)
        return session
