"""The robots in the loop: field, U-bots with their own firmware, radios, vision, team server.

``Arena`` wires the pieces of docs/architecture.md's picture and steps them together on
the physics substep grid::

    RobotClient ──command bytes──► BluetoothLink ──► Firmware (via SimHal)
         ▲                                               │ duties, kicks
         │ vision frames + status bytes                  ▼
    VisionServer ◄──────── true poses ───────── World (pymunk, drives)

Each robot boots at its own time, so the robots' 20 ms periods are not in
lockstep; each firmware is the unpatched ``controllers.Firmware``. A strategy
drives robot ``i`` through ``arena.clients[i]`` (targets, kicks, dribbler)
and sees only ``arena.latest_frame`` and the clients' status packets; the
truth is in ``arena.world`` for debugging, rewards and tests.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np
from mypy_extensions import mypyc_attr

from controllers import Firmware, FirmwareConfig
from controllers.config import Geometry
from controllers.param_checks import ParameterError
from teamserver.client import NativeTransport, RobotClient
from ubot_env.bluetooth_link import BluetoothLink, LinkChannel, LinkParams
from ubot_env.params import RobotParams, WorldParams
from ubot_env.sim_hal import SimHal
from ubot_env.vision import NEVER_MS, VisionFrame, VisionProfile, VisionServer, vision_profile
from ubot_env.world import World

Pose = tuple[float, float, float]


def firmware_config_for(robot: RobotParams, base: FirmwareConfig | None = None) -> FirmwareConfig:
    """``base`` with its geometry taken from the robot, so firmware and plant agree."""
    base = base if base is not None else FirmwareConfig()
    counts = robot.motor.counts_per_wheel_rev
    if abs(counts - round(counts)) > 1e-9:
        raise ParameterError(f"MotorParams: counts per wheel turn must be whole (got {counts})")
    geometry = Geometry(wheel_radius=robot.wheel.radius, wheel_base=robot.wheel_base,
                        counts_per_rev=int(round(counts)))
    return dataclasses.replace(base, geometry=geometry)


class ArenaClient(Protocol):
    """What the arena drives at each substep: a ``RobotClient``, or something standing in
    for one (``fieldlink.simulated_field`` puts a serial-port bridge in a client's place)."""

    next_command_ms: int

    def reset(self, now_ms: int) -> None: ...

    def update(self, now_ms: int) -> None: ...

    def on_vision(self, capture_ms: int, pose: tuple[float, float, float] | None) -> None: ...


@mypyc_attr(serializable=True)  # pickles without calling __init__
class LinkEnd(NativeTransport):
    """The team server's end of one robot's link, as a ``teamserver.client.Transport``
    (a ``NativeTransport``: the compiled client calls it natively).

    Like ``SimHal`` it reads the world's clock from its compiled ``PlantClock``: the
    client calls these for every command and status packet."""

    __slots__ = ("_to_robot", "_to_server", "_world", "_clock")

    def __init__(self, link: BluetoothLink, world: World) -> None:
        self._to_robot = link.to_robot
        self._to_server = link.to_server
        self._world = world
        self._clock = world.clock

    def write(self, data: bytes) -> None:
        self._to_robot.send(self._clock.time_ms * 1000, data)

    def read(self) -> bytes:
        return self._to_server.receive(self._clock.time_ms * 1000)

    def ready(self) -> bool:
        return self._to_robot.idle_at_us(self._clock.time_ms * 1000)


@mypyc_attr(serializable=True)  # pickles without calling __init__
class Arena:
    """A field of U-bots in the loop.

    Args:
        robots: one ``RobotParams`` per robot, or a count of default robots. Each is a
            design: at every ``reset`` the arena builds a fresh robot to it, drawing the
            deviations of its wheels, motors and centre of mass from the design's
            ``tolerances`` (``ubot_env.manufacturing``). A design whose tolerances are
            ``ManufacturingTolerances.none()`` is built exactly as it says.
        world: field, ball and timing.
        vision: a profile name (``lab``, ``ssl``, ``ideal``) or a ``VisionProfile``.
        link: the Bluetooth link of every robot.
        firmware: the firmware configuration (one for all, or one per robot);
            its geometry is replaced by each robot's own.
        command_rate: team-server commands per second per robot (paper: 60).
        known_start: whether each firmware boots knowing where it was placed
            (otherwise it waits for its first vision fix).
    """

    def __init__(self, robots: Sequence[RobotParams] | int = 4, world: WorldParams | None = None,
                 vision: str | VisionProfile = "lab", link: LinkParams | None = None,
                 firmware: FirmwareConfig | Sequence[FirmwareConfig] | None = None,
                 command_rate: int = 60, known_start: bool = True) -> None:
        self.world = World(world, robots)
        self._clock = self.world.clock  # the world's own, shared (its copies' too)
        n = self.n_robots = self.world.n_robots
        self.designs: tuple[RobotParams, ...] = self.world.robot_params
        self.vision_profile = vision_profile(vision)
        self.link_params = link if link is not None else LinkParams()
        per_robot: Sequence[FirmwareConfig | None] = (
            [firmware] * n if firmware is None or isinstance(firmware, FirmwareConfig)
            else firmware)
        if len(per_robot) != n:
            raise ParameterError(f"Arena firmware: need {n} configurations, got {len(per_robot)}")
        self.firmware_configs = [firmware_config_for(rp, fc) for rp, fc
                                 in zip(self.world.robot_params, per_robot, strict=True)]
        substep_ms = self.world.params.timing.substep_ms
        self._tick_ms = [fc.timing.tick_ms for fc in self.firmware_configs]
        if any(tick % substep_ms for tick in self._tick_ms):
            raise ParameterError("Arena: the firmware's tick_ms must be a multiple of the "
                                 f"physics substep_ms ({substep_ms} ms)")
        # Every firmware ticks at every substep (the default): once all have booted, step()
        # need not work out whose tick is due.
        self._tick_every_substep = all(tick == substep_ms for tick in self._tick_ms)
        self.command_rate = command_rate
        self.known_start = known_start
        self.rng = np.random.default_rng()
        self.links = [BluetoothLink(self.link_params, self.rng) for _ in range(n)]
        self.vision = VisionServer(self.vision_profile, n, self.rng)
        expected_latency = self.link_params.expected_latency_ms
        # RobotClients, unless someone put a stand-in in one's place (typed for that).
        self.clients: list[ArenaClient] = [
            RobotClient(i, LinkEnd(self.links[i], self.world), command_rate,
                        link_latency_ms=expected_latency) for i in range(n)]
        self.hals: list[SimHal] = []
        self.firmwares: list[Firmware] = []
        self.latest_frame: VisionFrame | None = None
        # Called with every vision frame as it reaches the team server, oldest first
        # (an env's ball tracker, a logger); they survive ``reset``.
        self.frame_listeners: list[Callable[[VisionFrame], None]] = []
        # Built from seed 0 until a reset says otherwise: a reset that keeps the robots where
        # they stand reads their poses back from bodies as last built, to the last bit, so
        # an unseeded first build made Arena(...).reset(seed=s) differ from run to run.
        self.reset(seed=0)

    # --- episode ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None, poses: Sequence[Pose] | None = None,
              ball: tuple[float, float] = (0.0, 0.0),
              rng: np.random.Generator | None = None,
              boot_offsets_ms: Sequence[int] | None = None) -> None:
        """Place robots and ball, boot fresh firmware at staggered times, clear radios.

        ``boot_offsets_ms`` fixes when each robot powers up after ``now`` (whole ticks,
        within one period) instead of drawing it: tests that swap robots use it.
        """
        self.rng = rng if rng is not None else np.random.default_rng(seed)
        world = self.world
        # Robots as built: fresh deviations from each design, drawn first; every drive
        # powers up at rest (the firmware boots afresh below).
        for i, design in enumerate(self.designs):
            if not design.tolerances.zero:
                world.rebuild_robot(i, design.drawn(self.rng))
        world.reset_drives()
        if poses is not None:
            if len(poses) != self.n_robots:
                raise ValueError(f"reset: need {self.n_robots} poses, got {len(poses)}")
            for i, pose in enumerate(poses):
                world.set_robot_pose(i, *pose)
        world.set_ball(*ball)
        world.duties[:] = 0.0
        world.dribbler[:] = 0.0
        now = world.time_ms
        for link in self.links:
            link.reset(self.rng)
        self.vision.reset(now, self.rng)
        self.latest_frame = None
        # Robots power up at different moments, so their periods are not in lockstep.
        if boot_offsets_ms is None:
            self.boot_ms = [now + fc.timing.tick_ms
                            * int(self.rng.integers(0, fc.timing.period_ticks))
                            for fc in self.firmware_configs]
        else:
            if len(boot_offsets_ms) != self.n_robots:
                raise ValueError(f"reset: need {self.n_robots} boot offsets, got "
                                 f"{len(boot_offsets_ms)}")
            for offset, fc in zip(boot_offsets_ms, self.firmware_configs, strict=True):
                t = fc.timing
                if offset % t.tick_ms or not 0 <= offset < t.tick_ms * t.period_ticks:
                    raise ValueError(f"reset: boot offsets must be whole {t.tick_ms} ms ticks "
                                     f"within one period (got {offset!r})")
            self.boot_ms = [now + int(offset) for offset in boot_offsets_ms]
        self.hals = [SimHal(world, i, self.links[i], self.boot_ms[i])
                     for i in range(self.n_robots)]
        self.firmwares = []
        for i, config in enumerate(self.firmware_configs):
            if self.known_start:
                config = dataclasses.replace(config, initial_pose=world.robot_pose(i))
            self.firmwares.append(Firmware(self.hals[i], config))
        for client in self.clients:
            client.reset(now)
        self._plan_steps()

    def _plan_steps(self) -> None:
        """What ``step`` calls, worked out once per episode rather than once per call."""
        self._client_links = list(zip(self.clients, (link.to_server for link in self.links),
                                      strict=True))
        # The same, typed as RobotClients when every client is one (the usual case): the
        # compiled substep then reads and calls them natively, not by name.
        self._robot_clients: list[tuple[RobotClient, LinkChannel]] | None = (
            [(client, channel) for client, channel in self._client_links
             if isinstance(client, RobotClient)]
            if all(isinstance(client, RobotClient) for client in self.clients) else None)
        self._firmware_ticks = [(fw, boot, tick) for fw, boot, tick
                                in zip(self.firmwares, self.boot_ms, self._tick_ms, strict=True)]
        # From this time on, with every firmware ticking at every substep, all tick.
        self._all_booted_ms = (max(self.boot_ms, default=0) if self._tick_every_substep
                               else NEVER_MS)
        self._planned_for = (self.firmwares, self.boot_ms)

    # --- time ------------------------------------------------------------------------------
    @property
    def time_ms(self) -> int:
        return self.world.time_ms

    def step(self, substeps: int = 1) -> None:
        """Advance everything by ``substeps`` physics substeps (2 ms each by default).

        Each substep, in this order: vision frames that have arrived go to the listeners
        and the clients; each client reads its link and sends a command if one is due;
        each firmware whose tick falls on this substep ticks; the camera captures if a
        frame is due; the plant steps. What is not due is skipped, never deferred: a
        client is called only when a command is due or bytes have reached its end of the
        link (otherwise ``RobotClient.update`` does nothing), the vision server only at
        its capture and arrival instants. So every packet and frame goes exactly when it
        would if everything were called every substep.
        """
        world = self.world
        native = world.native_steps  # World.step's compiled path, without its frame
        for _ in range(substeps):
            self.substep_io()
            if not native.step(1):
                world.step(1)

    def substep_io(self) -> None:
        """One substep's work around the plant, at the world's present time: all that
        ``step`` does in a substep but the plant's own step (frames to the listeners and
        clients, the clients' commands, the firmware ticks due, the camera's capture).
        ``step`` calls it before each plant step; something that steps many arenas' plants
        in one call (``ubot_env.lockstep``) calls it for each arena first."""
        planned_firmwares, planned_boots = self._planned_for
        if planned_firmwares is not self.firmwares or planned_boots is not self.boot_ms:
            self._plan_steps()  # someone replaced them since reset
        world, vision = self.world, self.vision
        clients = self._client_links
        robot_clients = self._robot_clients
        now = self._clock.time_ms  # World.time_ms, read from its compiled clock
        if now >= vision.next_arrival_ms:
            for frame in vision.poll(now):
                self.latest_frame = frame
                for listener in self.frame_listeners:
                    listener(frame)
                if robot_clients is not None:  # native calls, as below
                    for (robot_client, _), pose in zip(robot_clients, frame.robots,
                                                       strict=True):
                        robot_client.on_vision(frame.capture_ms, pose)
                else:
                    for (client, _), pose in zip(clients, frame.robots, strict=True):
                        client.on_vision(frame.capture_ms, pose)
        now_us = now * 1000
        if robot_clients is not None:  # the same loop, on RobotClients: native calls
            for robot_client, channel in robot_clients:
                if now >= robot_client.next_command_ms or now_us >= channel.next_arrival_us:
                    robot_client.update(now)
        else:
            for client, from_robot in clients:
                if now >= client.next_command_ms or now_us >= from_robot.next_arrival_us:
                    client.update(now)
        if now >= self._all_booted_ms:
            for firmware in self.firmwares:  # Firmware.tick: a native call once compiled
                firmware.tick()
        else:
            for firmware, boot, every in self._firmware_ticks:
                since = now - boot
                if since >= 0 and since % every == 0:
                    firmware.tick()
        if now >= vision.next_capture_ms:
            vision.capture(now, self.true_poses(), world.ball_xy())

    def run_ms(self, ms: int) -> None:
        self.step(ms // self.world.params.timing.substep_ms)

    def true_poses(self) -> np.ndarray:
        """(n, 3) true x, y, θ: the truth, for the vision server, rewards and tests."""
        return self.world.robot_poses()
