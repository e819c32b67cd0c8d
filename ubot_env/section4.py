"""The paper's Section 4 protocol, run on the simulated U-bot in the loop.

Every measurement goes through the whole stack: the team-server client sends
the paper's command packets over the simulated Bluetooth link, the unpatched
firmware drives the plant, and vision arrives late as the profile says. Times
and errors are read from the true poses, as the paper read them from SSL-Vision
"with the lag compensated".

- **Moves** (0.5 m and 4 m): 20 tries, the robot's heading at 0/45/90/180° to the
  direction of motion and kept constant; the time until the robot is within
  50 mm of the goal, its heading error then, and its position error after 1 s
  more of waiting (the paper: it "repositions further" on vision alone).
- **Dead-reckoning drift**: 10 s of aggressive driving (a new target anywhere on
  the field every second) with no vision; how far odometry ends from the truth.
- **Kick**: ball speed at force level 9 with the enhanced and the 2015 driver.
- **Top speed and acceleration**, against the top SSL robots of 2013.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers import FirmwareConfig
from ubot_env.arena import Arena
from ubot_env.config import override
from ubot_env.params import RobotParams
from ubot_env.tuning_session import LinkTuningSession
from ubot_env.vision import VisionProfile, vision_profile

REACH_RADIUS = 0.05  # m; the paper's "within 50 mm of the destination"
HEADING_OFFSETS = (0.0, 45.0, 90.0, 180.0)  # deg, robot heading to the direction of motion
# The paper compares with SKUBA and CMDragons 2013 [16-17] without giving figures, and we
# could not read those papers here. We take the brief's figures for top SSL robots:
# about 3 m/s, and 3-7 m/s² of which 2013's robots sat at the low end (3.5 m/s²).
SSL_2013_TOP_SPEED = 3.0  # m/s
SSL_2013_ACCELERATION = 3.5  # m/s²
PAPER = {  # Sec. 4, worst of 20 tries
    "short_time": 1.7, "short_heading": 3.0, "long_time": 4.2, "long_heading": 5.0,
    "drift": 0.100, "kick": 2.8, "kick_2015": 1.4, "speed_ratio": 2 / 3, "accel_ratio": 1 / 2,
}


@dataclass(frozen=True)
class MoveTrial:
    distance: float  # m
    direction: float  # rad, world frame
    heading_offset: float  # deg, heading relative to the direction of motion
    reached_s: float | None  # s to come within 50 mm; None: not within the timeout
    heading_error_deg: float | None  # at that moment
    max_heading_deviation_deg: float  # during the whole move
    error_at_reach: float | None  # m
    error_after_wait: float | None  # m, after the extra second
    trace: dict[str, np.ndarray] = field(default_factory=dict, repr=False)


@dataclass(frozen=True)
class DriftTrial:
    position_drift: float  # m, odometry against the truth after the run
    heading_drift_deg: float


@dataclass
class Section4Report:
    vision: str
    short: list[MoveTrial]
    long: list[MoveTrial]
    drift: list[DriftTrial]
    kick_speed: float  # m/s, enhanced driver, level 9
    kick_speed_2015: float  # m/s
    top_speed: float  # m/s
    acceleration: float  # m/s²

    def summary(self) -> dict[str, float]:
        def worst(trials, key):
            values = [getattr(t, key) for t in trials if getattr(t, key) is not None]
            return max(values, key=abs) if values else math.nan

        def mean(trials, key):
            values = [getattr(t, key) for t in trials if getattr(t, key) is not None]
            return float(np.mean(values)) if values else math.nan

        return {
            "short_reached": sum(t.reached_s is not None for t in self.short),
            "short_time": worst(self.short, "reached_s"),
            "short_heading": abs(worst(self.short, "heading_error_deg")),
            "long_reached": sum(t.reached_s is not None for t in self.long),
            "long_time": worst(self.long, "reached_s"),
            "long_heading": abs(worst(self.long, "heading_error_deg")),
            "long_heading_during": worst(self.long, "max_heading_deviation_deg"),
            "wait_before": mean(self.short + self.long, "error_at_reach"),
            "wait_after": mean(self.short + self.long, "error_after_wait"),
            "wait_improved": float(np.mean([t.error_after_wait < t.error_at_reach
                                            for t in self.short + self.long
                                            if t.error_after_wait is not None])),
            "drift_max": max(d.position_drift for d in self.drift),
            "drift_median": float(np.median([d.position_drift for d in self.drift])),
            "kick": self.kick_speed,
            "kick_2015": self.kick_speed_2015,
            "top_speed": self.top_speed,
            "acceleration": self.acceleration,
            "speed_ratio": self.top_speed / SSL_2013_TOP_SPEED,
            "accel_ratio": self.acceleration / SSL_2013_ACCELERATION,
        }


def _angle_error(a: float, b: float) -> float:
    return math.remainder(a - b, 2 * math.pi)


def _hold(arena: Arena, pose: tuple[float, float, float], ms: int) -> None:
    """Command robot 0 to hold ``pose`` for ``ms``: vision fixes arrive, the robot settles."""
    arena.clients[0].set_target(*pose)
    arena.run_ms(ms)


def run_move(arena: Arena, distance: float, direction: float, heading_offset: float,
             seed: int, settle_ms: int = 1500, timeout_ms: int = 10_000,
             wait_ms: int = 1000, record: bool = False) -> MoveTrial:
    """One move, centred on the field: settle at the start, then command the goal."""
    heading = direction + math.radians(heading_offset)
    cx, cy = math.cos(direction) * distance / 2, math.sin(direction) * distance / 2
    start, goal = (-cx, -cy, heading), (cx, cy, heading)
    arena.reset(seed=seed, poses=[start], ball=(0.0, arena.world.params.field.half_width))
    _hold(arena, start, settle_ms)
    arena.clients[0].set_target(*goal)
    t0 = arena.time_ms
    trace: dict[str, list] = {k: [] for k in ("t", "true", "fused", "odometry")}
    reached = heading_error = error_at = None
    worst_heading = 0.0
    end = t0 + timeout_ms
    while arena.time_ms < end:
        arena.step()
        x, y, theta = arena.world.robot_pose(0)
        worst_heading = max(worst_heading, abs(_angle_error(theta, heading)))
        if record and (arena.time_ms - t0) % 20 == 0:
            fw = arena.firmwares[0]
            trace["t"].append((arena.time_ms - t0) / 1000)
            trace["true"].append((x, y, theta))
            trace["fused"].append(fw.pose)
            trace["odometry"].append(fw.dead_reckoned_pose)
        if reached is None and math.hypot(x - goal[0], y - goal[1]) <= REACH_RADIUS:
            reached = (arena.time_ms - t0) / 1000
            heading_error = math.degrees(_angle_error(theta, heading))
            error_at = math.hypot(x - goal[0], y - goal[1])
            end = arena.time_ms + wait_ms  # the paper's extra second of waiting
    x, y, _ = arena.world.robot_pose(0)
    return MoveTrial(
        distance, direction, heading_offset, reached, heading_error,
        math.degrees(worst_heading), error_at,
        math.hypot(x - goal[0], y - goal[1]) if reached is not None else None,
        {k: np.asarray(v) for k, v in trace.items()} if record else {},
    )


def move_directions(distance: float, tries: int, rng: np.random.Generator) -> list[float]:
    """Directions for the moves: any for short moves; long ones must fit the field, so
    within 35° of the field's length, either way."""
    if distance < 2.0:
        return list(rng.uniform(-math.pi, math.pi, tries))
    return [float(rng.uniform(-0.6, 0.6)) + (math.pi if k % 2 else 0.0) for k in range(tries)]


def _trial_seeds(rng: np.random.Generator, tries: int) -> list[int]:
    return [int(s) for s in rng.integers(0, 2**31 - 1, tries)]


def move_protocol(arena: Arena, distance: float, tries: int = 20, seed: int = 0,
                  record: bool = False) -> list[MoveTrial]:
    rng = np.random.default_rng(seed)
    directions = move_directions(distance, tries, rng)
    seeds = _trial_seeds(rng, tries)
    return [run_move(arena, distance, directions[k], HEADING_OFFSETS[k % 4], seeds[k],
                     record=record) for k in range(tries)]


BLIND = VisionProfile(name="blind", frame_drop=1.0)  # the camera is off


def drift_trial(arena: Arena, seed: int, seconds: float = 10.0) -> DriftTrial:
    """Aggressive driving on odometry alone: a new target every 0.8–1.2 s, anywhere."""
    rng = np.random.default_rng(seed)
    f = arena.world.params.field
    arena.reset(seed=seed, poses=[(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))],
                ball=(0.0, f.half_width))
    client = arena.clients[0]
    end = arena.time_ms + int(seconds * 1000)
    while arena.time_ms < end:
        client.set_target(float(rng.uniform(-0.7, 0.7) * f.half_length),
                          float(rng.uniform(-0.7, 0.7) * f.half_width),
                          float(rng.uniform(-math.pi, math.pi)))
        arena.run_ms(min(int(rng.integers(800, 1201)), end - arena.time_ms))
    x, y, theta = arena.world.robot_pose(0)
    ox, oy, otheta = arena.firmwares[0].dead_reckoned_pose
    return DriftTrial(math.hypot(ox - x, oy - y), abs(math.degrees(_angle_error(otheta, theta))))


def kick_speed(profile: str = "enhanced", vision: str | VisionProfile = "ssl",
               seed: int = 0) -> float:
    """Ball speed (m/s) of a force-9 kick, commanded over the link as a team server does."""
    robot = override(RobotParams(), **{"kicker.profile": profile})
    arena = Arena([robot], vision=vision)
    arena.reset(seed=seed, poses=[(0.0, 0.0, 0.0)])
    arena.world.set_ball(*arena.world.ball_at_mouth(0))
    client = arena.clients[0]
    client.set_ball(dribbler=9)
    _hold(arena, (0.0, 0.0, 0.0), 500)
    client.set_ball(kick="now", kick_force=9)
    best = 0.0
    for _ in range(250):  # 0.5 s
        arena.step()
        _, _, vx, vy = arena.world.ball_state()
        best = max(best, math.hypot(vx, vy))
    return best


def top_speed_and_acceleration(vision: str | VisionProfile = "ssl",
                               seed: int = 0) -> tuple[float, float]:
    """Forward top speed and acceleration (m/s, m/s²) over a 5 m dash along the field."""
    arena = Arena(1, vision=vision)
    arena.reset(seed=seed, poses=[(-2.5, 0.0, 0.0)], ball=(0.0, 2.0))
    _hold(arena, (-2.5, 0.0, 0.0), 1000)
    arena.clients[0].set_target(2.5, 0.0, 0.0)
    speeds = []
    for _ in range(2000):  # 4 s at 2 ms
        arena.step()
        vx, vy, _ = arena.world.robot_velocity(0)
        speeds.append(math.hypot(vx, vy))
    speed = np.asarray(speeds)
    top = float(speed.max())
    # Acceleration as robots are usually quoted: the mean from 10 % to 90 % of top speed.
    t10 = int(np.argmax(speed >= 0.1 * top))
    t90 = int(np.argmax(speed >= 0.9 * top))
    accel = 0.8 * top / max((t90 - t10) * arena.world.dt, arena.world.dt)
    return top, accel


def step_response(loop: str, amplitude: float, duration: float,
                  vision: str | VisionProfile = "ssl", seed: int = 0,
                  firmware: FirmwareConfig | None = None):
    """A step test run over the link with the robot's online tuning protocol (Sec. 3.3),
    on a robot booted with ``firmware`` (default gains if None).

    Returns the ``controllers.tuning_client.StepResponse`` the robot streamed back:
    (t, set point, measurement, controller output) per 20 ms sample.
    """
    arena = Arena(1, vision=vision, firmware=firmware)
    arena.reset(seed=seed, poses=[(-1.0, 0.0, 0.0)], ball=(0.0, 2.0))
    _hold(arena, (-1.0, 0.0, 0.0), 1000)
    session = LinkTuningSession.for_arena(arena)
    try:
        return session.step_test(loop, amplitude, duration)
    finally:
        session.close()


def fusion_trace(vision: str | VisionProfile = "lab", seed: int = 0) -> MoveTrial:
    """A 4 m move and its traces: true, fused and dead-reckoned poses (the fusion at work)."""
    arena = Arena(1, vision=vision)
    return run_move(arena, 4.0, 0.0, 0.0, seed, record=True, wait_ms=2000)


def run_section4(vision: str | VisionProfile = "lab", tries: int = 20, seed: int = 0,
                 record: bool = False) -> Section4Report:
    profile = vision_profile(vision)
    # One seed for the whole protocol; each part draws its own from it.
    short_seed, long_seed, drift_seed, other = (
        int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(4))
    arena = Arena(1, vision=profile)
    short = move_protocol(arena, 0.5, tries, short_seed, record)
    long = move_protocol(arena, 4.0, tries, long_seed, record)
    blind = Arena(1, vision=BLIND)
    drift = [drift_trial(blind, s)
             for s in _trial_seeds(np.random.default_rng(drift_seed), tries)]
    top, accel = top_speed_and_acceleration(profile, other)
    return Section4Report(profile.name, short, long, drift,
                          kick_speed("enhanced", profile, other),
                          kick_speed("2015", profile, other), top, accel)


def markdown_table(reports: list[Section4Report]) -> str:
    """The paper's figures beside ours, one column per vision profile."""
    s = [r.summary() for r in reports]
    head = "| test (worst of the tries) | paper | " + " | ".join(
        f"ours, {r.vision} vision" for r in reports) + " |"
    rows = [head, "|" + " --- |" * (2 + len(reports))]

    def row(name, paper, fmt):
        rows.append(f"| {name} | {paper} | " + " | ".join(fmt(x) for x in s) + " |")

    row("0.5 m move: time to within 50 mm", "≤ 1.7 s",
        lambda x: f"{x['short_time']:.2f} s ({x['short_reached']}/{len(reports[0].short)})")
    row("0.5 m move: heading error", "< ±3°", lambda x: f"{x['short_heading']:.1f}°")
    row("4 m move: time to within 50 mm", "≤ 4.2 s",
        lambda x: f"{x['long_time']:.2f} s ({x['long_reached']}/{len(reports[0].long)})")
    row("4 m move: heading error", "< ±5°", lambda x: f"{x['long_heading']:.1f}° "
        f"(≤ {x['long_heading_during']:.1f}° on the way)")
    row("1 s more waiting: position error", "repositions further",
        lambda x: f"{1000 * x['wait_before']:.0f} → {1000 * x['wait_after']:.0f} mm "
        f"({100 * x['wait_improved']:.0f} % of tries)")
    row("dead reckoning only, 10 s aggressive", "up to ≈ 100 mm",
        lambda x: f"{1000 * x['drift_max']:.0f} mm (median {1000 * x['drift_median']:.0f})")
    row("kick, level 9", "2.8 m/s (2015 driver 1.4)",
        lambda x: f"{x['kick']:.2f} m/s ({x['kick_2015']:.2f})")
    row(f"top speed vs SSL 2013 ({SSL_2013_TOP_SPEED} m/s)", "≈ 2/3",
        lambda x: f"{x['top_speed']:.2f} m/s = {x['speed_ratio']:.2f}")
    row(f"acceleration vs SSL 2013 ({SSL_2013_ACCELERATION} m/s²)", "≈ 1/2",
        lambda x: f"{x['acceleration']:.2f} m/s² = {x['accel_ratio']:.2f}")
    return "\n".join(rows)
