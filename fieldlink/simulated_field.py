"""Simulated U-bots behind serial ports and an SSL-Vision feed: hardware, to a team server.

:class:`SimulatedField` runs an ``ubot_env.arena.Arena`` (the robots' own firmware, their
Bluetooth radios, the plant, the vision server) in real time and gives it the field's
interfaces instead of in-process team-server clients:

- each robot's radio ends in a **pseudo-terminal** (:class:`PtyPort`): a team server opens
  the path it is given (a symlink to the terminal, as ``/dev/rfcomm0`` is a stable name for
  a Bluetooth port) with ``fieldlink.serial_transport.SerialTransport`` as it would open
  the real robot's port. Bytes written there go through the simulated Bluetooth link
  (baud, latency, loss as ``LinkParams`` say) to the firmware, and its status packets and
  tuning replies come back the same way. :meth:`PtyPort.drop` and :meth:`PtyPort.restore`
  take the port away and bring it back, as a Bluetooth link drops and reconnects.
- the vision server's frames are **published** as SSL-Vision packets over UDP
  (``fieldlink.vision_udp.VisionPublisher``; 224.5.23.2:10006 on the loopback by default)
  when they arrive, each stamped with its capture and send times, so its latency is the
  vision profile's;
- with four robots, the **referee** of ``ubot_env.referee`` watches the truth: it places the
  ball again when it leaves the field or sticks, and after a goal it puts the robots in the
  kick-off formation and reboots them (robots put down by hand and switched on). A real
  field has people for that; the score is in :attr:`SimulatedField.score`. Given a
  ``game_controller`` address, what a game controller would say of each event goes out as
  SSL Referee messages (``fieldlink.sim_game_controller``), so a team server plays a
  refereed match.

The robots' firmware runs with its command watchdog on (``FIELD_WATCHDOG_MS``), as a field
robot's should be flashed (docs/field.md): a team server that dies leaves no robot driving.
Pass ``firmware=FirmwareConfig()`` for the paper's firmware, which has none.

Robots with no port keep the arena's own client, which sends them only vision: they hold
their start pose (an absent team).

Time: the arena steps whole 2 ms substeps whenever a ``ScaledClock`` says they are due, so
simulated time follows the wall clock times ``speed`` (see ``fieldlink.clock``); a team
server talking to it must run its clock at the same ``speed``. If a step ever takes longer
than real time allows, the field falls behind and catches up; ``max_lag_ms`` says by how
much (simulated ms) it was ever late.
"""

from __future__ import annotations

import dataclasses
import errno
import os
import threading
import time
import tty
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controllers import FirmwareConfig
from controllers.config import Link
from fieldlink.clock import ScaledClock
from fieldlink.game_controller import GameControllerAddress
from fieldlink.sim_game_controller import SimulatedGameController
from fieldlink.ssl_vision import VisionIds
from fieldlink.vision_udp import VisionAddress, VisionPublisher
from ubot_env.arena import Arena, LinkEnd
from ubot_env.bluetooth_link import LinkParams
from ubot_env.faults import WATCHDOG_MS
from ubot_env.referee import MatchEvent, MatchRules, Referee
from ubot_env.vision import VisionFrame, VisionProfile

Pose = tuple[float, float, float]
# ms; the firmware's command watchdog on a field: the reliability suite's figure (12 commands
# in a row lost at 60/s; docs/reliability.md). The firmware's own default stays off.
FIELD_WATCHDOG_MS = WATCHDOG_MS


def field_firmware(watchdog_ms: int | None = FIELD_WATCHDOG_MS) -> FirmwareConfig:
    """The firmware a field robot runs: the default one, with the command watchdog at
    ``watchdog_ms`` (None: off, the paper's)."""
    return FirmwareConfig(link=Link(watchdog_ms=watchdog_ms))


class PtyPort:
    """A pseudo-terminal standing in for one robot's serial port.

    The simulated robot holds the master end; ``path`` is a symlink to the slave end,
    which the team server opens. Both ends are raw (no echo, no line editing); writes that
    find the terminal full (nobody reading) are dropped and counted, as a Bluetooth module
    with no connection drops what its robot sends.

    The field's thread reads and writes while another (a test, an operator) may drop or
    restore the link: one lock keeps a descriptor from being closed, or its number reused by
    the next terminal, in the middle of a read or write.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._master: int | None = None
        self._slave: int | None = None
        self._lock = threading.Lock()
        self.bytes_dropped = 0
        self.restore()

    @property
    def up(self) -> bool:
        return self._master is not None

    @property
    def device(self) -> str | None:
        """The terminal the symlink points at now (``/dev/pts/N``)."""
        return os.ttyname(self._slave) if self._slave is not None else None

    def restore(self) -> None:
        """Open a fresh terminal and point ``path`` at it (the link is back)."""
        with self._lock:
            if self.up:
                return
            master, slave = os.openpty()
            tty.setraw(slave)
            os.set_blocking(master, False)
            # Holding the slave open too keeps the master readable while no one has it open.
            self._master, self._slave = master, slave
        self.path.parent.mkdir(parents=True, exist_ok=True)
        temporary = self.path.with_name(self.path.name + ".new")
        if temporary.is_symlink():
            temporary.unlink()
        temporary.symlink_to(os.ttyname(slave))
        os.replace(temporary, self.path)

    def drop(self) -> None:
        """Close the terminal and remove ``path`` (the link is gone): the team server's
        port fails on its next read or write."""
        with self._lock:
            if not self.up:
                return
            for fd in (self._master, self._slave):
                try:
                    os.close(fd)
                except OSError:
                    pass
            self._master = self._slave = None
        if self.path.is_symlink():
            self.path.unlink()

    close = drop

    def read(self) -> bytes:
        chunks = []
        with self._lock:
            while self._master is not None:
                try:
                    data = os.read(self._master, 4096)
                except BlockingIOError:
                    break
                except OSError as exc:
                    if exc.errno == errno.EIO:  # no one has the other end open
                        break
                    raise
                if not data:
                    break
                chunks.append(data)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        with self._lock:
            if self._master is None:
                sent = 0
            else:
                try:
                    sent = os.write(self._master, data)
                except (BlockingIOError, OSError):
                    sent = 0
        self.bytes_dropped += len(data) - sent


@dataclass
class BridgeCounters:
    bytes_to_robot: int = 0
    bytes_to_server: int = 0


class SerialBridge:
    """Takes a team-server client's place in the arena for one robot: moves the bytes between
    the robot's simulated radio and a serial port, both ways (the robot's Bluetooth module).

    The arena calls the same methods it calls on a ``RobotClient``: ``reset``, ``on_vision``
    (ignored: vision goes out over UDP) and ``update``, when ``next_command_ms`` is due (every
    ``poll_ms``, to read the port) or when bytes from the robot have arrived.
    """

    def __init__(self, link_end: LinkEnd, port: PtyPort, poll_ms: int = 2) -> None:
        self.link_end = link_end
        self.port = port
        self.poll_ms = poll_ms
        self.next_command_ms = 0
        self.counters = BridgeCounters()

    def reset(self, now_ms: int) -> None:
        self.next_command_ms = now_ms

    def on_vision(self, capture_ms: int, pose: Pose | None) -> None:
        pass

    def update(self, now_ms: int) -> None:
        data = self.port.read()
        if data:
            self.link_end.write(data)
            self.counters.bytes_to_robot += len(data)
        out = self.link_end.read()
        if out:
            self.port.write(out)
            self.counters.bytes_to_server += len(out)
        self.next_command_ms = now_ms + self.poll_ms


class SimulatedField:
    """U-bots, their radios ending in pseudo-terminals, and a vision feed over UDP.

    Args:
        ports: one path per robot where its port appears (None: that robot has no port and
            holds still); four robots are blue 0, blue 1, yellow 0, yellow 1.
        vision: the vision profile (``ssl`` by default: 35–45 ms late, 60 fps).
        address: where vision goes (SSL-Vision's group and port on the loopback).
        ids: the SSL robot ids of the robots (default: blue 0, 1, yellow 0, 1).
        link: the robots' radios (``Arena``'s default).
        firmware: the robots' firmware (default: :func:`field_firmware`, the watchdog on).
        rules: the referee's rules, four robots only (default ``MatchRules()``;
            the duration does not apply: the field runs until stopped).
        poses: start poses (default: the kick-off formation with four robots, else the
            centre line, 1 m apart).
        speed: simulated time per real time (``fieldlink.clock``).
        seed: the arena's generator.
        on_event: called with each referee event (goals, balls out, kick-offs).
        game_controller: where the referee's Referee messages go (four robots only;
            None: none are sent). The first half lasts ``rules.duration_s``.
    """

    def __init__(self, ports: Sequence[str | os.PathLike | None], *,
                 vision: str | VisionProfile = "ssl", address: VisionAddress | None = None,
                 ids: VisionIds | None = None, link: LinkParams | None = None,
                 firmware: FirmwareConfig | None = None, rules: MatchRules | None = None,
                 poses: Sequence[Pose] | None = None, speed: float = 1.0, seed: int = 0,
                 on_event: Callable[[MatchEvent], None] | None = None,
                 game_controller: GameControllerAddress | None = None) -> None:
        n = len(ports)
        if n < 1:
            raise ValueError("SimulatedField needs at least one robot")
        self.arena = Arena(robots=n, vision=vision, link=link,
                           firmware=firmware if firmware is not None else field_firmware(),
                           known_start=True)
        self.ids = ids if ids is not None else VisionIds(VisionIds().robots[:n] if n <= 4
                                                         else tuple(("blue", i) for i in range(n)))
        if len(self.ids.robots) != n:
            raise ValueError(f"SimulatedField: {n} robots but {len(self.ids.robots)} vision ids")
        self.speed = speed
        self.on_event = on_event
        self.rng = np.random.default_rng(seed)
        world = self.arena.world
        self.referee = None
        if n == 4:
            # The field plays on after every goal: the team servers keep the time.
            rules = dataclasses.replace(rules if rules is not None else MatchRules(),
                                        goal_ends_episode=False, goal_limit=None)
            self.referee = Referee(rules,
                                   world.params.field, world.params.ball.radius,
                                   max(rp.radius for rp in world.robot_params),
                                   world.params.timing.tick_ms)
        # The socket first: an address it cannot send from fails before a port is made.
        epoch_s = time.time()
        self.publisher = VisionPublisher(address if address is not None else VisionAddress(),
                                         self.ids, world.params.field, epoch_s=epoch_s)
        self.game_controller = None
        self.ports: list[PtyPort | None] = []
        try:
            if game_controller is not None and self.referee is not None:
                self.game_controller = SimulatedGameController(
                    game_controller, self.referee.rules.duration_s, epoch_s)
            for p in ports:
                self.ports.append(PtyPort(p) if p is not None else None)
        except OSError:  # (a folder that cannot hold the symlink): undo what was made
            for made in self.ports:
                if made is not None:
                    made.close()
            self.publisher.close()
            if self.game_controller is not None:
                self.game_controller.close()
            raise
        self.bridges: list[SerialBridge | None] = []
        for i, port in enumerate(self.ports):
            bridge = None
            if port is not None:
                bridge = SerialBridge(self.arena.clients[i].transport, port)
                self.arena.clients[i] = bridge
            self.bridges.append(bridge)
        self.arena.frame_listeners.append(self._publish)
        self.frames_published = 0
        self.events: list[MatchEvent] = []
        self.max_lag_ms = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        if self.referee is not None:
            self._event(self.referee.start(self.rng))
        if poses is None:
            poses = (self.referee.formation(self.rng) if self.referee is not None
                     else [(0.0, (n - 1) / 2 - i, 0.0) for i in range(n)])
        self.arena.reset(poses=poses, rng=self.rng)
        # One substep before the clock starts: the first one compiles the plant's kernel
        # (a quarter of a second), which would put the field that far behind.
        self.arena.step(1)
        self._start_ms = self.arena.time_ms

    # --- what a watcher sees ----------------------------------------------------------------
    @property
    def score(self) -> tuple[int, int]:
        """(blue, yellow), by the referee."""
        s = self.referee.score if self.referee is not None else None
        return (s.blue, s.yellow) if s is not None else (0, 0)

    @property
    def match_ms(self) -> int:
        return self.arena.time_ms - self._start_ms

    def _publish(self, frame: VisionFrame) -> None:
        self.publisher.publish(frame)
        self.frames_published += 1

    def _event(self, event: MatchEvent) -> None:
        self.events.append(event)
        if self.game_controller is not None:
            self.game_controller.on_event(event, self.score)
        if self.on_event is not None:
            self.on_event(event)

    # --- running ----------------------------------------------------------------------------
    def step_ticks(self, ticks: int) -> None:
        """Advance ``ticks`` 20 ms ticks now, as fast as possible (the referee once a tick)."""
        substeps = self.arena.world.substeps_per_tick
        for _ in range(ticks):
            self.arena.step(substeps)
            self._referee_tick()

    def _referee_tick(self) -> None:
        referee = self.referee
        if referee is None:
            return
        if self.game_controller is not None:
            self.game_controller.tick(self.match_ms)
        world = self.arena.world
        event = referee.check(self.match_ms, world.ball_state()[:2], world.robot_poses())
        if event is None:
            return
        self._event(event)
        if event.kind == "goal":
            self._event(referee.events[-1])  # the kick-off that follows
            self.arena.reset(poses=referee.formation(self.rng), ball=(0.0, 0.0), rng=self.rng)
        else:
            world.set_ball(*event.ball_to)

    def run(self, duration_s: float | None = None) -> None:
        """Run in real time (times ``speed``) until :meth:`stop` or ``duration_s`` of
        simulated time."""
        arena = self.arena
        substep_ms = arena.world.params.timing.substep_ms
        tick_ms = arena.world.params.timing.tick_ms
        clock = ScaledClock(self.speed, start_ms=arena.time_ms)
        end_ms = None if duration_s is None else arena.time_ms + int(duration_s * 1000)
        while not self._stop.is_set() and (end_ms is None or arena.time_ms < end_ms):
            target = clock.now_ms() if end_ms is None else min(clock.now_ms(), end_ms)
            lag = target - arena.time_ms
            if lag < substep_ms:
                clock.sleep_until(arena.time_ms + substep_ms)
                continue
            self.max_lag_ms = max(self.max_lag_ms, lag - substep_ms)
            while arena.time_ms + substep_ms <= target:
                # Up to the next tick's end, where the referee looks (the ports are read at
                # every substep in there).
                to_tick = tick_ms - (arena.time_ms - self._start_ms) % tick_ms
                n = min(to_tick, target - arena.time_ms) // substep_ms
                arena.step(max(1, n))
                if (arena.time_ms - self._start_ms) % tick_ms == 0:
                    self._referee_tick()

    def start(self) -> SimulatedField:
        """Run in a background thread (until :meth:`stop`)."""
        self._stop.clear()
        self._thread = threading.Thread(target=self.run, daemon=True, name="simulated field")
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
            self._thread = None

    def close(self) -> None:
        self.stop()
        for port in self.ports:
            if port is not None:
                port.close()
        self.publisher.close()
        if self.game_controller is not None:
            self.game_controller.close()

    def __enter__(self) -> SimulatedField:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
