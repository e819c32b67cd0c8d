"""The paper's Section 4 protocol, run on the simulated U-bot in the loop.

Every measurement goes through the whole stack: the team-server client sends
the paper's command packets over the simulated Bluetooth link, the unpatched
firmware drives the plant, and vision arrives late as the profile says. Times
and errors are read from the true poses, as the paper read them from SSL-Vision
"with the lag compensated". Every try is a fresh robot built to the design
(``ubot_env.manufacturing``): the spread across tries comes from robot variation
and noise, as on a real field.

- **Moves** (0.5 m and 4 m): 20 tries, the robot's heading at 0/45/90/180° to the
  direction of motion and kept constant; the time until the robot is within
  50 mm of the goal, the largest heading error on the way there (the paper: "while
  keeping the orientation constant ... with error in the angle under ±3°") and the
  one on arrival, what the robot itself believed then, and its position and heading
  errors after 1 s more of waiting (the paper: it "repositions more correctly" on vision
  alone).
- **Vision off** (``vision="off"``): the same moves on dead reckoning alone: the
  control for the claim that vision, not the loops' approach, does the repositioning.
- **Dead-reckoning drift**: 10 s of aggressive driving (a new target anywhere on
  the field every second) with no vision; how far odometry ends from the truth.
- **Kick**: ball speed at force level 9 with the enhanced and the 2015 driver.
- **Top speed and acceleration**: the plant's own envelope (``ubot_env.envelope``),
  against a leading SSL robot of the time, and the closed-loop dash beside it.

``ubot_env.section4_bands`` judges a run: the two-sided band of every row, whether it is a
validation or an input, and the tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from controllers import FirmwareConfig
from controllers.param_checks import override
from teamserver.tuning_session import LinkTuningSession
from ubot_env.arena import Arena
from ubot_env.envelope import Envelope, MoveBound, measure_envelope, move_bounds
from ubot_env.manufacturing import ManufacturingTolerances
from ubot_env.params import RobotParams
from ubot_env.vision import VisionProfile, vision_profile

REACH_RADIUS = 0.05  # m; the paper's "within 50 mm of the destination"
HEADING_OFFSETS = (0.0, 45.0, 90.0, 180.0)  # deg, robot heading to the direction of motion
# The paper compares with SKUBA and CMDragons 2013 [16-17] without giving figures, and
# their team papers could not be read here. A leading SSL robot of the time, from its
# team's own published configuration: ER-Force's 2014 generation
# (robotics-erlangen/framework, config/robots/generation_2014.txt): v_max 3 m/s, forward
# acceleration 3.6 m/s² (its strategy's planning limit; 4.5 m/s² braking).
SSL_TOP_SPEED = 3.0  # m/s
SSL_ACCELERATION = 3.6  # m/s²
PAPER = {  # Sec. 4, worst of 20 tries
    "short_time": 1.7, "short_heading": 3.0, "long_time": 4.2, "long_heading": 5.0,
    "drift": 0.100, "kick": 2.8, "kick_2015": 1.4, "speed_ratio": 2 / 3, "accel_ratio": 1 / 2,
}
VISION_COLUMNS = ("lab", "ssl", "off")
# The camera off: dead reckoning alone (the firmware still knows where it was placed).
OFF = VisionProfile(name="off", frame_drop=1.0)


@dataclass(frozen=True)
class MoveTrial:
    distance: float  # m
    direction: float  # rad, world frame
    heading_offset: float  # deg, heading relative to the direction of motion
    reached_s: float | None  # s to come within 50 mm; None: not within the timeout
    heading_error_deg: float | None  # at that moment
    max_heading_deviation_deg: float  # the largest on the way there (or to the timeout)
    error_at_reach: float | None  # m
    error_after_wait: float | None  # m, after the extra second
    heading_after_wait_deg: float | None = None  # after the extra second
    belief_error_at_reach: float | None = None  # m; the robot's fused pose against the truth
    belief_heading_error_deg: float | None = None  # its fused heading against the truth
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
    top_speed: float  # m/s, the closed-loop dash
    acceleration: float  # m/s², the closed-loop dash (10-90 % of its top speed)
    envelope: Envelope | None = None  # the plant's own (the design, exactly as built)
    bounds: list[MoveBound] = field(default_factory=list)

    def summary(self) -> dict[str, float]:
        moves = self.short + self.long

        def values(trials, key):
            return [getattr(t, key) for t in trials if getattr(t, key) is not None]

        def worst(trials, key):
            v = values(trials, key)
            return max(v, key=abs) if v else math.nan

        def mean(trials, key, absolute=False):
            v = values(trials, key)
            return float(np.mean(np.abs(v) if absolute else v)) if v else math.nan

        waited = [t for t in moves if t.error_after_wait is not None]
        out = {
            "short_reached": sum(t.reached_s is not None for t in self.short),
            "short_time": worst(self.short, "reached_s"),
            "short_heading": worst(self.short, "max_heading_deviation_deg"),
            "short_heading_arrival": abs(worst(self.short, "heading_error_deg")),
            "long_reached": sum(t.reached_s is not None for t in self.long),
            "long_time": worst(self.long, "reached_s"),
            "long_heading": worst(self.long, "max_heading_deviation_deg"),
            "long_heading_arrival": abs(worst(self.long, "heading_error_deg")),
            "wait_before": mean(moves, "error_at_reach"),
            "wait_after": mean(moves, "error_after_wait"),
            "wait_improved": (float(np.mean([t.error_after_wait < t.error_at_reach
                                             for t in waited])) if waited else math.nan),
            "wait_heading_before": mean(moves, "heading_error_deg", absolute=True),
            "wait_heading_after": mean(moves, "heading_after_wait_deg", absolute=True),
            "belief_error": mean(moves, "belief_error_at_reach"),
            "belief_error_worst": worst(moves, "belief_error_at_reach"),
            "belief_heading": mean(moves, "belief_heading_error_deg", absolute=True),
            "drift_max": max(d.position_drift for d in self.drift),
            "drift_median": float(np.median([d.position_drift for d in self.drift])),
            "kick": self.kick_speed,
            "kick_2015": self.kick_speed_2015,
            "dash_top_speed": self.top_speed,
            "dash_acceleration": self.acceleration,
        }
        if self.envelope is not None:
            e = self.envelope
            out.update(top_speed=e.top_speed, acceleration=e.peak_acceleration,
                       deceleration=e.peak_deceleration,
                       speed_ratio=e.top_speed / SSL_TOP_SPEED,
                       accel_ratio=e.peak_acceleration / SSL_ACCELERATION)
        for b in self.bounds:
            name = "short" if b.distance < 2.0 else "long"
            out[f"{name}_bound_reach"] = b.reach_s
            out[f"{name}_bound_stop"] = b.stop_s
        return out


def _angle_error(a: float, b: float) -> float:
    return math.remainder(a - b, 2 * math.pi)


class _TruthLog:
    """Robot 0's true pose at each of the last few periods' substeps, to compare the
    firmware's estimates with the truth at the moment they are for (``pose_time_ms``):
    they are up to a period old, and a robot at 1.9 m/s moves 38 mm in a period."""

    def __init__(self, arena: Arena, keep_ms: int = 60) -> None:
        self._arena = arena
        self._keep = keep_ms
        self._poses: dict[int, tuple[float, float, float]] = {}

    def step(self, substeps: int = 1) -> None:
        """Step the arena, keeping the truth as the firmware's encoders see it (each
        substep's pose before the plant moves on)."""
        arena, poses = self._arena, self._poses
        for _ in range(substeps):
            now = arena.time_ms
            poses[now] = arena.world.robot_pose(0)
            poses.pop(now - self._keep, None)
            arena.step()

    def at_estimate(self) -> tuple[float, float, float]:
        """The true pose when the encoders behind robot 0's estimate were read."""
        t = self._arena.boot_ms[0] + self._arena.firmwares[0].pose_time_ms
        return self._poses.get(t, self._arena.world.robot_pose(0))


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
    # "then": the truth when the encoders behind the fused and dead-reckoned poses were read
    trace: dict[str, list] = {k: [] for k in ("t", "true", "then", "fused", "odometry")}
    reached = heading_error = error_at = belief = belief_heading = None
    worst_heading = 0.0
    end = t0 + timeout_ms
    fw = arena.firmwares[0]
    truth = _TruthLog(arena)
    while arena.time_ms < end:
        truth.step()
        x, y, theta = arena.world.robot_pose(0)
        if reached is None:
            worst_heading = max(worst_heading, abs(_angle_error(theta, heading)))
        if record and (arena.time_ms - t0) % 20 == 0:
            trace["t"].append((arena.time_ms - t0) / 1000)
            trace["true"].append((x, y, theta))
            trace["then"].append(truth.at_estimate())
            trace["fused"].append(fw.pose)
            trace["odometry"].append(fw.dead_reckoned_pose)
        if reached is None and math.hypot(x - goal[0], y - goal[1]) <= REACH_RADIUS:
            reached = (arena.time_ms - t0) / 1000
            heading_error = math.degrees(_angle_error(theta, heading))
            error_at = math.hypot(x - goal[0], y - goal[1])
            fx, fy, ftheta = fw.pose
            tx, ty, ttheta = truth.at_estimate()
            belief = math.hypot(fx - tx, fy - ty)
            belief_heading = math.degrees(_angle_error(ftheta, ttheta))
            end = arena.time_ms + wait_ms  # the paper's extra second of waiting
    x, y, theta = arena.world.robot_pose(0)
    waited = reached is not None
    return MoveTrial(
        distance, direction, heading_offset, reached, heading_error,
        math.degrees(worst_heading), error_at,
        math.hypot(x - goal[0], y - goal[1]) if waited else None,
        math.degrees(_angle_error(theta, heading)) if waited else None,
        belief, belief_heading,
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


def drift_trial(arena: Arena, seed: int, seconds: float = 10.0) -> DriftTrial:
    """Aggressive driving on odometry alone: a new target every 0.8–1.2 s, anywhere."""
    rng = np.random.default_rng(seed)
    f = arena.world.params.field
    arena.reset(seed=seed, poses=[(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))],
                ball=(0.0, f.half_width))
    client = arena.clients[0]
    end = arena.time_ms + int(seconds * 1000)
    truth = _TruthLog(arena)
    substep_ms = arena.world.params.timing.substep_ms
    while arena.time_ms < end:
        client.set_target(float(rng.uniform(-0.7, 0.7) * f.half_length),
                          float(rng.uniform(-0.7, 0.7) * f.half_width),
                          float(rng.uniform(-math.pi, math.pi)))
        truth.step(min(int(rng.integers(800, 1201)), end - arena.time_ms) // substep_ms)
    # Odometry against the truth at the moment its encoders were read.
    x, y, theta = truth.at_estimate()
    ox, oy, otheta = arena.firmwares[0].dead_reckoned_pose
    return DriftTrial(math.hypot(ox - x, oy - y), abs(math.degrees(_angle_error(otheta, theta))))


def kick_speed(profile: str = "enhanced", vision: str | VisionProfile = "ssl",
               seed: int = 0, robot: RobotParams | None = None,
               firmware: FirmwareConfig | None = None) -> float:
    """Ball speed (m/s) of a force-9 kick, commanded over the link as a team server does."""
    robot = override(robot if robot is not None else RobotParams(),
                     **{"kicker.profile": profile})
    arena = Arena([robot], vision=_profile(vision), firmware=firmware)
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


def top_speed_and_acceleration(vision: str | VisionProfile = "ssl", seed: int = 0,
                               robot: RobotParams | None = None,
                               firmware: FirmwareConfig | None = None) -> tuple[float, float]:
    """Forward top speed and acceleration (m/s, m/s²) over a 5 m dash along the field, with
    the firmware in the loop (its gains and set-point shaping)."""
    arena = Arena([robot if robot is not None else RobotParams()], vision=_profile(vision),
                  firmware=firmware)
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
                  firmware: FirmwareConfig | None = None, robot: RobotParams | None = None):
    """A step test run over the link with the robot's online tuning protocol (Sec. 3.3),
    on a robot booted with ``firmware`` (default gains if None).

    Returns the ``controllers.tuning_client.StepResponse`` the robot streamed back:
    (t, set point, measurement, controller output) per 20 ms sample.
    """
    arena = Arena([robot if robot is not None else RobotParams()], vision=_profile(vision),
                  firmware=firmware)
    arena.reset(seed=seed, poses=[(-1.0, 0.0, 0.0)], ball=(0.0, 2.0))
    _hold(arena, (-1.0, 0.0, 0.0), 1000)
    session = LinkTuningSession.for_arena(arena)
    try:
        return session.step_test(loop, amplitude, duration)
    finally:
        session.close()


def fusion_trace(vision: str | VisionProfile = "lab", seed: int = 0,
                 robot: RobotParams | None = None) -> MoveTrial:
    """A 4 m move and its traces: true, fused and dead-reckoned poses (the fusion at work)."""
    arena = Arena([robot if robot is not None else RobotParams()], vision=_profile(vision))
    return run_move(arena, 4.0, 0.0, 0.0, seed, record=True, wait_ms=2000)


def _profile(vision: str | VisionProfile) -> VisionProfile:
    return OFF if vision == "off" else vision_profile(vision)


@dataclass(frozen=True)
class SharedParts:
    """What does not depend on the vision profile, measured once for all columns."""

    drift: list[DriftTrial]
    kick_speed: float
    kick_speed_2015: float
    envelope: Envelope
    bounds: list[MoveBound]


def _seeds(seed: int) -> tuple[int, int, int, int]:
    """One seed for the whole protocol; each part draws its own from it."""
    short, long, drift, other = (int(s.generate_state(1)[0])
                                 for s in np.random.SeedSequence(seed).spawn(4))
    return short, long, drift, other


def shared_parts(tries: int = 20, seed: int = 0, robot: RobotParams | None = None,
                 firmware: FirmwareConfig | None = None) -> SharedParts:
    """The drift test (no vision), both kicks and the plant's envelope."""
    design = robot if robot is not None else RobotParams()
    _, _, drift_seed, other = _seeds(seed)
    blind = Arena([design], vision=OFF, firmware=firmware)
    drift = [drift_trial(blind, s)
             for s in _trial_seeds(np.random.default_rng(drift_seed), tries)]
    envelope, bounds = physical_envelope(design)
    return SharedParts(drift, kick_speed("enhanced", "ssl", other, design, firmware),
                       kick_speed("2015", "ssl", other, design, firmware), envelope, bounds)


def run_section4(vision: str | VisionProfile = "lab", tries: int = 20, seed: int = 0,
                 record: bool = False, robot: RobotParams | None = None,
                 firmware: FirmwareConfig | None = None,
                 shared: SharedParts | None = None) -> Section4Report:
    """The whole protocol with one vision profile (``"off"``: dead reckoning alone) on
    fresh robots built to ``robot`` (default: the U-bot's design) running ``firmware``.
    ``shared`` passes the vision-independent parts measured once for several columns."""
    profile = _profile(vision)
    design = robot if robot is not None else RobotParams()
    short_seed, long_seed, _, other = _seeds(seed)
    arena = Arena([design], vision=profile, firmware=firmware)
    short = move_protocol(arena, 0.5, tries, short_seed, record)
    long = move_protocol(arena, 4.0, tries, long_seed, record)
    top, accel = top_speed_and_acceleration(profile, other, design, firmware)
    if shared is None:
        shared = shared_parts(tries, seed, design, firmware)
    return Section4Report(profile.name, short, long, shared.drift, shared.kick_speed,
                          shared.kick_speed_2015, top, accel, shared.envelope,
                          shared.bounds)


def physical_envelope(robot: RobotParams | None = None) -> tuple[Envelope, list[MoveBound]]:
    """The design's envelope and bang-bang move bounds, the robot exactly as designed."""
    exact = replace(robot if robot is not None else RobotParams(),
                    tolerances=ManufacturingTolerances.none())
    return measure_envelope(exact), move_bounds((0.5, 4.0), REACH_RADIUS, exact)


def run_columns(visions: tuple[str | VisionProfile, ...] = VISION_COLUMNS, tries: int = 20,
                seed: int = 0,
                record: bool = False, robot: RobotParams | None = None,
                firmware: FirmwareConfig | None = None) -> list[Section4Report]:
    """The protocol once per vision column, the vision-independent parts measured once."""
    shared = shared_parts(tries, seed, robot, firmware)
    return [run_section4(v, tries, seed, record, robot, firmware, shared) for v in visions]


@dataclass(frozen=True)
class AgeSensitivity:
    """The moves with latency the capture stamp does not see (``unseen_latency_ms``)."""

    vision: str
    unseen_ms: int
    belief_error: float  # m, mean over the moves at the moment of reach
    belief_error_worst: float  # m
    wait_after: float  # m, mean position error after the extra second
    short_time: float  # s, worst
    long_time: float  # s, worst


def age_sensitivity(vision: str = "lab", unseen_ms: tuple[int, ...] = (0, 100, 200, 400),
                    tries: int = 10, seed: int = 0, robot: RobotParams | None = None,
                    firmware: FirmwareConfig | None = None) -> list[AgeSensitivity]:
    """How much the fusion suffers when frames are older than their stamps say: the same
    moves (same seeds) with each amount of unseen latency."""
    base = vision_profile(vision)
    design = robot if robot is not None else RobotParams()
    short_seed, long_seed, _, _ = _seeds(seed)
    out = []
    for unseen in unseen_ms:
        profile = replace(base, unseen_latency_ms=int(unseen))
        arena = Arena([design], vision=profile, firmware=firmware)
        short = move_protocol(arena, 0.5, tries, short_seed)
        long = move_protocol(arena, 4.0, tries, long_seed)
        report = Section4Report(base.name, short, long, [DriftTrial(0.0, 0.0)], 0.0, 0.0,
                                0.0, 0.0)
        s = report.summary()
        out.append(AgeSensitivity(base.name, int(unseen), s["belief_error"],
                                  s["belief_error_worst"], s["wait_after"], s["short_time"],
                                  s["long_time"]))
    return out
