"""One team's team server on real I/O: its robots' serial ports, the vision feed, the wall clock.

:class:`FieldTeamServer` does for one team what ``UbotSoccer2v2`` does for its agents, with
the same parts: a ``RobotClient`` per robot (on any ``Transport``: a
``fieldlink.serial_transport.SerialTransport`` on the field, or a pseudo-terminal to
``fieldlink.simulated_field``), the env's ``VisionTracker`` and ``ObservationBuilder`` for the
49-entry observations, its ``ActionCodec`` for the actions, and the env's rules for ball
handling (one kick per "now", "on_ball" re-armed after the robot had the ball). So a
``TeamPolicy`` trained or scripted in the simulator runs unchanged on a field::

    server = FieldTeamServer("blue", transports, receiver, clock)
    policy.reset(TeamSpec("blue", server.agents, server.codec, server.field, 0.1))
    server.run(policy.act, duration_s=60)

However the team server ends (the match is over, an exception, Ctrl-C, SIGTERM), its last
act is :meth:`FieldTeamServer.stop_robots`: every robot is told to stop and hold where it
is, with its dribbler off and no kick.

With ``game`` (``fieldlink.game_commands.RefereedPlay``) the SSL game controller
referees: its commands are carried out on the clients (HALT at once, STOP slow and clear
of the ball, kick-off places, cards), and the observation's score, time since the last
restart and time left are the game controller's. Without it (no referee box), the score
reads 0–0, and the time since the last restart is the time since the match began.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from controllers import FirmwareConfig
from controllers.packet_types import KICK_NONE, VALID_BALL, VALID_TARGET, PacketError
from controllers.packets import CommandPacket, encode_command
from fieldlink.clock import ScaledClock
from teamserver.client import DEFAULT_LINK_LATENCY_MS, RobotClient, Transport
from teamserver.field import FieldLayout
from teamserver.state import AGENTS, TeamServerState  # noqa: F401 - AGENTS re-exported
from teamserver.team_frame import TEAMS
from teamserver.vision import VisionFrame

# The stop goes out this many times, one firmware period apart (ours: on a link that loses
# a frame now and then, one of three arrives).
STOP_REPEATS = 3
STOP_SPACING_MS = FirmwareConfig().timing.period_ms  # the robot reads commands once a period
STOP_FLUSH_S = 0.3  # s; the longest the stop waits for its bytes to leave the ports (ours)


def default_link_latency_ms() -> int:
    """The one-way latency a client adds to vision ages by default (ms): the simulated
    Arena's figure for its default link, ``teamserver.client.DEFAULT_LINK_LATENCY_MS``."""
    return DEFAULT_LINK_LATENCY_MS


class VisionSource(Protocol):
    def poll(self) -> list[VisionFrame]: ...


class GameSource(Protocol):
    """The game controller's side of a match (``fieldlink.game_commands.RefereedPlay``)."""

    heard: bool

    def service(self, server: FieldTeamServer, now_ms: int) -> None: ...

    def enforce(self, server: FieldTeamServer, urgent: bool = False) -> object: ...

    def goals(self, team: str) -> tuple[int, int]: ...

    def since_restart_s(self, now_ms: int) -> float | None: ...

    def time_left(self, default: float) -> float: ...


@dataclass
class FieldRun:
    """What one :meth:`FieldTeamServer.run` did."""

    match_ms: int = 0  # team-server ms from the first decision to the end
    ready_ms: int = 0  # ms spent waiting for the first status packets and vision frame
    ready: bool = False  # whether they came (else the match went ahead without them)
    decisions: int = 0
    late_decisions: int = 0  # decision instants skipped because the loop was late
    frames: int = 0  # vision frames received


class FieldTeamServer:
    """The team server of ``team``'s two robots.

    Args:
        team: ``"blue"`` or ``"yellow"``.
        transports: the byte pipes to robots ``_0`` and ``_1``.
        vision: a source of ``VisionFrame`` (robots in the order blue 0, blue 1, yellow 0,
            yellow 1), such as ``fieldlink.vision_udp.VisionReceiver``.
        clock: the team server's clock (``fieldlink.clock.ScaledClock``).
        field: the field's sizes (SSL 2013 by default; ``VisionReceiver.geometry`` has
            the real one's).
        duration_s: the match's length (the observation's time left).
        decision_ms: time between decisions (the env's default: 100 ms).
        relative_targets, relative_reach, dribbler_level, command_rate: as the env's.
        link_latency_ms: the radio's one-way latency, added to vision ages.
        game: the game controller's commands and score (None: no referee).
    """

    def __init__(self, team: str, transports: Sequence[Transport], vision: VisionSource,
                 clock: ScaledClock, field: FieldLayout | None = None,
                 duration_s: float = 120.0, decision_ms: int = 100,
                 relative_targets: bool = False, relative_reach: float = 1.0,
                 dribbler_level: int = 9, command_rate: int = 60,
                 link_latency_ms: int | None = None, game: GameSource | None = None) -> None:
        if team not in TEAMS:
            raise ValueError(f"team must be one of {TEAMS} (got {team!r})")
        if len(transports) != 2:
            raise ValueError(f"a team has two robots: need 2 transports, got {len(transports)}")
        if not isinstance(decision_ms, int) or decision_ms < 1:
            raise ValueError(f"decision_ms must be a whole number of ms >= 1 "
                             f"(got {decision_ms!r})")
        if not duration_s > 0:
            raise ValueError(f"duration_s must be > 0 (got {duration_s!r})")
        self.team = team
        self.agents = (f"{team}_0", f"{team}_1")
        self.field = field if field is not None else FieldLayout()
        self.vision = vision
        self.game = game
        self.clock = clock
        self.duration_ms = int(round(duration_s * 1000))
        self.decision_ms = decision_ms
        self.dribbler_level = dribbler_level
        # The same bookkeeping as the env's team servers (teamserver.state).
        self.state = TeamServerState(self.agents, self.field, relative_targets, relative_reach,
                                     dribbler_level)
        self.codec = self.state.codec
        self.tracker = self.state.tracker
        latency = DEFAULT_LINK_LATENCY_MS if link_latency_ms is None else link_latency_ms
        self.clients = {agent: RobotClient(self.state.index[agent], transport, command_rate,
                                           link_latency_ms=latency)
                        for agent, transport in zip(self.agents, transports, strict=True)}
        self.state.attach(self.clients)
        self._start_ms = clock.now_ms()
        self.start(self._start_ms)

    # --- the match's clock ------------------------------------------------------------------
    def start(self, now_ms: int) -> None:
        """The match begins at ``now_ms``; what the clients and the tracker knew is kept."""
        self._start_ms = now_ms

    def elapsed_ms(self, now_ms: int) -> int:
        return now_ms - self._start_ms

    # --- the link ---------------------------------------------------------------------------
    def service(self, now_ms: int) -> int:
        """Take in the vision frames that have arrived, then let every client read its link
        and send its command if one is due. Returns the number of frames taken in."""
        frames = self.vision.poll()
        index = self.state.index
        for frame in frames:
            self.state.on_frame(frame)
            for agent, client in self.clients.items():
                client.on_vision(frame.capture_ms, frame.robots[index[agent]])
        if self.game is not None:  # a new command is carried out before commands go out
            self.game.service(self, now_ms)
        for client in self.clients.values():
            client.update(now_ms)
        self.note_statuses()
        return len(frames)

    def note_statuses(self) -> None:
        """Remember which robots' status packets have shown the ball in the mouth since
        their kick-on-ball was armed (the env looks once a tick; :meth:`service` does)."""
        self.state.note_statuses()

    def ready(self) -> bool:
        """Whether every robot has reported, a vision frame has come in and (refereed)
        the game controller has spoken."""
        return self.tracker.frames > 0 and all(c.status is not None
                                               for c in self.clients.values()) \
            and (self.game is None or self.game.heard)

    # --- what the policy sees ---------------------------------------------------------------
    def observations(self, now_ms: int) -> dict[str, np.ndarray]:
        """Each agent's observation vector now (the env's, in the team frame)."""
        elapsed = self.elapsed_ms(now_ms)
        left = max(0.0, 1.0 - elapsed / self.duration_ms)
        score, since = (0, 0), max(0.0, elapsed / 1000.0)
        if self.game is not None:
            ours, theirs = self.game.goals(self.team)
            score = (ours, theirs) if self.team == TEAMS[0] else (theirs, ours)
            left = self.game.time_left(left)
            restart = self.game.since_restart_s(now_ms)
            since = since if restart is None else restart
        return self.state.observations(now_ms, score, left, since)

    # --- what the policy says ---------------------------------------------------------------
    def apply(self, actions: Mapping[str, Any]) -> None:
        """Carry out the agents' actions (an agent left out holds its target), as the env
        does: all are checked before any is applied."""
        checked = self.state.check_actions(actions)
        for agent, action in checked.items():
            self.state.apply(agent, action)

    def stop_robots(self, repeats: int = STOP_REPEATS, flush_s: float = STOP_FLUSH_S) -> \
            dict[str, int]:
        """Tell both robots to stop and hold where they are (module :func:`stop_robots`):
        the last thing a team server does, however it ends."""
        return stop_robots(self.clients, self.clock, repeats, flush_s)

    # --- the loop ---------------------------------------------------------------------------
    def run(self, act: Callable[[dict[str, np.ndarray]], Mapping[str, Any]],
            duration_s: float | None = None, ready_timeout_s: float = 5.0,
            poll_ms: int = 2,
            on_decision: Callable[[FieldTeamServer, int], None] | None = None) -> FieldRun:
        """Wait (up to ``ready_timeout_s``) for the robots' first status packets and a vision
        frame, then play: a decision every ``decision_ms`` (``act(observations) ->
        actions``), the links serviced every ``poll_ms`` in between, until ``duration_s``
        (default: the match's) has passed on the clock."""
        clock, result = self.clock, FieldRun()
        waited_from = clock.now_ms()
        while not self.ready() and clock.now_ms() - waited_from < ready_timeout_s * 1000.0 \
                * clock.speed:
            result.frames += self.service(clock.now_ms())
            clock.sleep_until(clock.now_ms() + poll_ms)
        now = clock.now_ms()
        result.ready_ms = now - waited_from
        result.ready = self.ready()
        self.start(now)
        length_ms = self.duration_ms if duration_s is None else int(round(duration_s * 1000))
        end_ms, next_decision = now + length_ms, now
        while now < end_ms:
            result.frames += self.service(now)
            if now >= next_decision:
                self.apply(act(self.observations(now)))
                if self.game is not None:  # the referee's orders over the policy's
                    self.game.enforce(self)
                result.decisions += 1
                if on_decision is not None:
                    on_decision(self, now)
                next_decision += self.decision_ms
                while next_decision <= now:  # the loop was held up: skip, never bunch up
                    next_decision += self.decision_ms
                    result.late_decisions += 1
            clock.sleep_until(min(now + poll_ms, next_decision))
            now = clock.now_ms()
        result.match_ms = now - self._start_ms
        return result


def link_report(server: FieldTeamServer) -> dict[str, dict]:
    """Per robot: what its client sent and heard, frames its parser dropped, and its
    transport's counters where it keeps any (a serial port's reconnections)."""
    out = {}
    for agent, client in server.clients.items():
        row = {**dataclasses.asdict(client.counters), "frames_ok": dict(client.parser.ok),
               "frames_dropped": dict(client.parser.dropped),
               "junk_bytes": client.parser.junk_bytes}
        counters = getattr(client.transport, "counters", None)
        if dataclasses.is_dataclass(counters):
            row["transport"] = dataclasses.asdict(counters)
            if hasattr(counters, "reconnects"):
                row["transport"]["reconnects"] = counters.reconnects
        out[agent] = row
    return out


def stop_pose(client: RobotClient) -> tuple[float, float, float] | None:
    """Where a robot stopping now should hold: the pose its last status packet reports (what
    its firmware believes), else the newest vision detection of it, else None."""
    st = client.status
    for pose in ((st.x, st.y, st.theta) if st is not None else None, client.vision):
        if pose is not None and all(math.isfinite(v) for v in pose):
            return pose
    return None


def stop_command(client: RobotClient) -> CommandPacket:
    """The protocol's "stop and hold": the target is where the robot is (:func:`stop_pose`),
    the dribbler off, no kick (force 0, kick command none). With no pose known, the ball
    handling alone (the robot then holds its last target: what the paper's firmware does
    with no command)."""
    packet = CommandPacket(kick_force=0, kick_command=KICK_NONE, dribbler=0,
                           validity=VALID_BALL)
    pose = stop_pose(client)
    if pose is not None:
        packet.target_x, packet.target_y, packet.target_theta = pose
        packet.validity |= VALID_TARGET
    return packet


def stop_robots(clients: Mapping[str, RobotClient], clock: ScaledClock,
                repeats: int = STOP_REPEATS, flush_s: float = STOP_FLUSH_S) -> dict[str, int]:
    """Tell every robot to stop and hold (:func:`stop_command`), ``repeats`` times one
    firmware period apart, then wait up to ``flush_s`` for the bytes to leave the ports.
    A port that fails does not keep the others from their stop. The clients keep the stop
    as their target and ball handling. Returns the stop commands written per robot (to a
    port that was up, where its transport says)."""
    frames: dict[str, bytes] = {}
    for agent, client in clients.items():
        packet = stop_command(client)
        try:
            frames[agent] = encode_command(packet)
        except PacketError:  # a pose beyond the packet's reach: stop the ball handling only
            packet.validity &= ~VALID_TARGET
            packet.target_x = packet.target_y = packet.target_theta = 0.0
            frames[agent] = encode_command(packet)
        if packet.validity & VALID_TARGET:
            client.set_target(packet.target_x, packet.target_y, packet.target_theta)
        else:  # never again the old target, should the client send another command
            client.clear_target()
        client.set_ball(dribbler=0, kick_force=0, kick="none")
    written = dict.fromkeys(clients, 0)
    for k in range(repeats):
        if k:
            clock.sleep_until(clock.now_ms() + STOP_SPACING_MS)
        for agent, client in clients.items():
            try:
                client.send_raw(frames[agent])
            except Exception:  # noqa: BLE001 - this robot's port is gone; stop the others
                continue
            # (a transport that keeps a port's state drops writes while it is down)
            written[agent] += bool(getattr(client.transport, "connected", True))
    deadline = clock.now_ms() + flush_s * 1000.0 * clock.speed
    while clock.now_ms() < deadline:
        try:
            if all(client.transport.ready() for client in clients.values()):
                break
        except Exception:  # noqa: BLE001 - a port that cannot say: the time is all we have
            pass
        clock.sleep_until(clock.now_ms() + 2)
    return written
