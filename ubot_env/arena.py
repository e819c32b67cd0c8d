"""The robots in the loop: field, U-bots with their own firmware, radios, vision, team server.

``Arena`` wires the pieces of the brief's diagram and steps them together on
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

import numpy as np

from controllers import Firmware, FirmwareConfig
from controllers.config import Geometry
from ubot_env.config import ParameterError
from ubot_env.link import BluetoothLink, LinkParams
from ubot_env.params import RobotParams, WorldParams
from ubot_env.sim_hal import SimHal
from ubot_env.team_server import RobotClient
from ubot_env.vision import VisionFrame, VisionProfile, VisionServer, vision_profile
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


class LinkEnd:
    """The team server's end of one robot's link, as a ``team_server.Transport``."""

    __slots__ = ("_link", "_world")

    def __init__(self, link: BluetoothLink, world: World) -> None:
        self._link = link
        self._world = world

    def write(self, data: bytes) -> None:
        self._link.to_robot.send(self._world.time_ms * 1000, data)

    def read(self) -> bytes:
        return self._link.to_server.receive(self._world.time_ms * 1000)

    def ready(self) -> bool:
        return self._link.to_robot.idle_at_us(self._world.time_ms * 1000)


class Arena:
    """A field of U-bots in the loop.

    Args:
        robots: one ``RobotParams`` per robot, or a count of default robots.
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
        n = self.n_robots = self.world.n_robots
        self.vision_profile = vision_profile(vision)
        self.link_params = link if link is not None else LinkParams()
        if firmware is None or isinstance(firmware, FirmwareConfig):
            firmware = [firmware] * n
        if len(firmware) != n:
            raise ParameterError(f"Arena firmware: need {n} configurations, got {len(firmware)}")
        self.firmware_configs = [firmware_config_for(rp, fc)
                                 for rp, fc in zip(self.world.robot_params, firmware, strict=True)]
        substep_ms = self.world.params.timing.substep_ms
        self._tick_ms = [fc.timing.tick_ms for fc in self.firmware_configs]
        if any(tick % substep_ms for tick in self._tick_ms):
            raise ParameterError("Arena: the firmware's tick_ms must be a multiple of the "
                                 f"physics substep_ms ({substep_ms} ms)")
        self.command_rate = command_rate
        self.known_start = known_start
        self.rng = np.random.default_rng()
        self.links = [BluetoothLink(self.link_params, self.rng) for _ in range(n)]
        self.vision = VisionServer(self.vision_profile, n, self.rng)
        expected_latency = (self.link_params.latency_ms + self.link_params.jitter_ms // 2
                            + self.link_params.transmit_us(37) // 1000)
        self.clients = [RobotClient(i, LinkEnd(self.links[i], self.world), command_rate,
                                    link_latency_ms=expected_latency) for i in range(n)]
        self.hals: list[SimHal] = []
        self.firmwares: list[Firmware] = []
        self.latest_frame: VisionFrame | None = None
        # Called with every vision frame as it reaches the team server, oldest first
        # (an env's ball tracker, a logger); they survive ``reset``.
        self.frame_listeners: list[Callable[[VisionFrame], None]] = []
        self.reset()

    # --- episode ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None, poses: Sequence[Pose] | None = None,
              ball: tuple[float, float] = (0.0, 0.0),
              rng: np.random.Generator | None = None) -> None:
        """Place robots and ball, boot fresh firmware at staggered times, clear radios."""
        self.rng = rng if rng is not None else np.random.default_rng(seed)
        world = self.world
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
        self.boot_ms = [now + fc.timing.tick_ms * int(self.rng.integers(0, fc.timing.period_ticks))
                        for fc in self.firmware_configs]
        self.hals = [SimHal(world, i, self.links[i], self.boot_ms[i])
                     for i in range(self.n_robots)]
        self.firmwares = []
        for i, config in enumerate(self.firmware_configs):
            if self.known_start:
                config = dataclasses.replace(config, initial_pose=world.robot_pose(i))
            self.firmwares.append(Firmware(self.hals[i], config))
        for client in self.clients:
            client.reset(now)

    # --- time ------------------------------------------------------------------------------
    @property
    def time_ms(self) -> int:
        return self.world.time_ms

    def step(self, substeps: int = 1) -> None:
        """Advance everything by ``substeps`` physics substeps (2 ms each by default)."""
        world, vision, clients = self.world, self.vision, self.clients
        firmwares, boot, ticks = self.firmwares, self.boot_ms, self._tick_ms
        for _ in range(substeps):
            now = world.time_ms
            for frame in vision.poll(now):
                self.latest_frame = frame
                for listener in self.frame_listeners:
                    listener(frame)
                for client, pose in zip(clients, frame.robots, strict=True):
                    client.on_vision(frame.capture_ms, pose)
            for client in clients:
                client.update(now)
            for i, fw in enumerate(firmwares):
                since = now - boot[i]
                if since >= 0 and since % ticks[i] == 0:
                    fw.tick()
            if vision.due(now):
                vision.capture(now, self.true_poses(), world.ball_state()[:2])
            world.step(1)

    def run_ms(self, ms: int) -> None:
        self.step(ms // self.world.params.timing.substep_ms)

    def true_poses(self) -> np.ndarray:
        """(n, 3) true x, y, θ: the truth, for the vision server, rewards and tests."""
        return self.world.robot_poses()
