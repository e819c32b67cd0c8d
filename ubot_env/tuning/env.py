"""``UbotPidTuning``: a gymnasium env in which an action is a set of PID gains for the U-bot,
and a step is a tuning experiment run over the robot's link, as a team server would run it.

See :class:`UbotPidTuning` for the interface, ``teamserver.tuning_features`` for what is measured
and the cost, ``teamserver.tuning_session`` for the experiments, and docs/tuning.md.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import gymnasium
import numpy as np

from controllers.config import LOOP_NAMES, FirmwareConfig, Gains, Limits
from controllers.param_checks import (
    ParameterError,
    override,
    require,
    require_int,
    require_positive,
)
from controllers.pid import PidGains
from teamserver.tuning_features import (
    MoveOutcome,
    MoveSummary,
    StepFeatures,
    TuningCost,
    step_features,
)
from teamserver.tuning_session import LinkTuningSession, TuningLinkError
from ubot_env.arena import Arena
from ubot_env.bluetooth_link import LinkParams
from ubot_env.params import RobotParams
from ubot_env.section4 import move_directions
from ubot_env.vision import VisionProfile, vision_profile

# The loops each group of gains sets: the three wheels share one motor type, and x and y
# must share theirs, or a diagonal move would bend (firmware.md: per-axis limits bent it).
GROUP_LOOPS = {"wheel": ("w1", "w2", "w3"), "translation": ("x", "y"), "heading": ("th",)}
MODES = {"wheel": ("wheel",), "position": ("translation", "heading"),
         "all": ("wheel", "translation", "heading")}


@dataclass(frozen=True)
class GainRange:
    """Where the search may put one gain; ``log`` searches it on a log scale."""

    low: float
    high: float
    log: bool = False

    def __post_init__(self) -> None:
        require(self, "high", self.high > self.low, "must be above low")
        require(self, "low", self.low > 0 or not self.log, "must be > 0 on a log scale")


# Ours: about a decade either side of the defaults (controllers/config.py) and of what
# SIMC gives (ubot_env.tuning.classical), within what the loops' units allow.
GAIN_RANGES: dict[str, dict[str, GainRange]] = {
    "wheel": {"kp": GainRange(0.05, 3.0, log=True),  # duty per m/s
              "ki": GainRange(0.2, 40.0, log=True),  # duty per m
              "kff": GainRange(0.3, 0.9)},  # duty per m/s; 1/1.78 carries the set point
    "translation": {"kp": GainRange(0.5, 12.0, log=True),  # 1/s
                    "ki": GainRange(0.0, 10.0),  # 1/s²
                    "kd": GainRange(0.0, 0.5)},  # 1 (m/s per m/s)
    "heading": {"kp": GainRange(0.5, 20.0, log=True),  # 1/s
                "ki": GainRange(0.0, 30.0),  # 1/s²
                "kd": GainRange(0.0, 0.5)},  # 1
}


# The position loops' set-point shaping (controllers.config.Limits) is firmware, not a
# gain: the robot's online tuning cannot change it over the link, so a search that includes
# it (``shaping=True``) flashes it at boot. Ours: from well under to well over what the
# drive can do (ubot_env.envelope: 1.9 m/s² accelerating, 3.7 m/s² braking).
SHAPING_RANGES: dict[str, GainRange] = {
    "max_acceleration": GainRange(0.3, 4.0),  # m/s²
    "max_deceleration": GainRange(0.5, 5.0),  # m/s²
}
SHAPING = "shaping"


class GainSpace:
    """The gains a mode searches, as named values (``"wheel.kp"``) and as actions in
    [-1, 1] (linear, or linear in log(gain)); other fields of each loop come from ``base``.
    With ``shaping``, modes with the position loops also search the firmware's set-point
    shaping (``"shaping.max_acceleration"``, ``"shaping.max_deceleration"``)."""

    def __init__(self, mode: str, base: Gains | None = None,
                 ranges: Mapping[str, Mapping[str, GainRange]] | None = None,
                 shaping: bool = False, limits: Limits | None = None) -> None:
        if mode not in MODES:
            raise ParameterError(f"UbotPidTuning mode must be one of {sorted(MODES)}, "
                                 f"got {mode!r}")
        self.mode = mode
        self.base = base if base is not None else Gains()
        self.base_limits = limits if limits is not None else Limits()
        ranges = ranges if ranges is not None else GAIN_RANGES
        parameters = [(f"{group}.{name}", r) for group in MODES[mode]
                      for name, r in ranges[group].items()]
        self.shaping = shaping and "translation" in MODES[mode]
        if self.shaping:
            parameters += [(f"{SHAPING}.{name}", r) for name, r in SHAPING_RANGES.items()]
        self.parameters: tuple[tuple[str, GainRange], ...] = tuple(parameters)
        self.names = tuple(name for name, _ in self.parameters)
        self.loops = tuple(loop for group in MODES[mode] for loop in GROUP_LOOPS[group])

    def values_from_action(self, action) -> dict[str, float]:
        a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        if a.shape != (len(self.parameters),):
            raise ValueError(f"action must have shape ({len(self.parameters)},), got {a.shape}")
        out = {}
        for (name, r), x in zip(self.parameters, a, strict=True):
            f = (x + 1.0) / 2.0
            out[name] = (math.exp(math.log(r.low) + f * math.log(r.high / r.low)) if r.log
                         else r.low + f * (r.high - r.low))
        return out

    def action_from_values(self, values: Mapping[str, float]) -> np.ndarray:
        """The action for named values (clipped into the ranges)."""
        out = []
        for name, r in self.parameters:
            v = min(max(float(values[name]), r.low), r.high)
            f = math.log(v / r.low) / math.log(r.high / r.low) if r.log else (
                (v - r.low) / (r.high - r.low))
            out.append(2.0 * f - 1.0)
        return np.asarray(out, dtype=np.float32)

    def values_of(self, gains: Gains, limits: Limits | None = None) -> dict[str, float]:
        """The named values of a full gain set (each group's first loop) and, with
        shaping, of ``limits`` (default: the base limits)."""
        limits = limits if limits is not None else self.base_limits
        out = {}
        for name, _ in self.parameters:
            group, field = name.split(".")
            source = limits if group == SHAPING else gains.of(GROUP_LOOPS[group][0])
            out[name] = getattr(source, field)
        return out

    def gains(self, values: Mapping[str, float]) -> dict[str, PidGains]:
        """The loops' gains for named values: ``base`` with those fields replaced."""
        changes: dict[str, dict[str, float]] = {}
        for name, _ in self.parameters:
            group, field = name.split(".")
            changes.setdefault(group, {})[field] = float(values[name])
        return {loop: dataclasses.replace(self.base.of(loop), **changes[group])
                for group in MODES[self.mode] for loop in GROUP_LOOPS[group]}

    def limits(self, values: Mapping[str, float]) -> dict[str, float]:
        """The set-point shaping's fields for named values (empty without shaping)."""
        return {name.split(".")[1]: float(values[name]) for name, _ in self.parameters
                if name.startswith(SHAPING + ".")}


@dataclass(frozen=True)
class MoveExperiment:
    """The position-loop experiment: the paper's Section 4 moves, as its test ran them.

    Each move is an ordinary command packet to a goal ``distance`` away, centred on the
    field, in a random direction drawn as ``ubot_env.section4.move_directions`` draws the
    report's (short moves any way; long ones within 35° of the field's length, to and fro),
    the robot facing 0, 45, 90 or 180° to the motion in turn and keeping that heading.
    Before each move the robot turns on the spot (a heading step test, scored as a turn),
    is driven to the start by command and holds ``settle`` s once vision sees it there,
    as the report's robot holds at its start.
    """

    heading_offsets: tuple[float, ...] = (0.0, 45.0, 90.0, 180.0)  # deg to the motion; Sec. 4
    repeats: int = 2  # tries of each distance at each heading
    short_distance: float = 0.5  # m; Sec. 4
    long_distance: float = 4.0  # m; Sec. 4
    settle: float = 1.5  # s held at the start (section4.run_move's settle)
    turn: float = 1.5  # s, the turn's heading step test (a 180° turn takes about 1 s)
    short_timeout: float = 4.0  # s; ours, more than twice the paper's 1.7 s
    long_timeout: float = 8.0  # s; ours, almost twice the paper's 4.2 s
    wait: float = 1.0  # s; the paper's extra second of waiting
    start: tuple[float, float, float] = (-2.0, 0.0, 0.0)  # m, m, rad; the robot boots here

    def __post_init__(self) -> None:
        require(self, "heading_offsets", len(self.heading_offsets) > 0, "must not be empty")
        require_int(self, "repeats", 1)
        require_positive(self, "short_distance", "long_distance", "settle", "turn",
                         "short_timeout", "long_timeout", "wait")

    def plan(self, rng: np.random.Generator) -> list[tuple[float, float, float]]:
        """(distance m, direction rad, heading offset deg) of every move, in order."""
        out = []
        for distance in (self.short_distance, self.long_distance):
            tries = self.repeats * len(self.heading_offsets)
            directions = move_directions(distance, tries, rng)
            out += [(distance, directions[k],
                     self.heading_offsets[k % len(self.heading_offsets)])
                    for k in range(tries)]
        return out


@dataclass(frozen=True)
class WheelExperiment:
    """The wheel-loop experiment: step tests of each wheel's set point."""

    amplitudes: tuple[float, ...] = (0.5, 1.4)  # m/s; a small step, and one that saturates
    duration: float = 0.6  # s; several wheel time constants (50–130 ms)
    rest: float = 0.3  # s between tests

    def __post_init__(self) -> None:
        require(self, "amplitudes", len(self.amplitudes) > 0
                and all(0 < abs(a) <= 1.6 for a in self.amplitudes),
                "must hold steps within the 1.6 m/s wheel limit")
        require_positive(self, "duration", "rest")


@dataclass(frozen=True)
class RobotVariation:
    """How each episode's robot differs from the design (drawn at reset).

    Every robot is built to the design with its manufacturing scatter (the design's
    ``tolerances``, drawn by the arena: wheels, motors, centre of mass). ``randomise``
    also changes the design itself within these ranges, for gains that hold on any U-bot.
    """

    randomise: bool = False
    mass: tuple[float, float] = (2.3, 2.9)  # kg; ±0.3 kg around 2.6 (battery, kicker)
    traction_friction: tuple[float, float] = (0.6, 1.0)  # 1; rubber on carpet (params.py)
    battery_voltage: tuple[float, float] = (11.1, 12.6)  # V; a 3S LiPo, nominal to full
    backlash_deg: tuple[float, float] = (1.0, 3.0)  # deg; cheap spur gearboxes (params.py)

    def __post_init__(self) -> None:
        for name in ("mass", "traction_friction", "battery_voltage", "backlash_deg"):
            low, high = getattr(self, name)
            require(self, name, 0 < low <= high, "must be (low, high) with 0 < low <= high")

    def draw(self, design: RobotParams, rng: np.random.Generator) -> RobotParams:
        """The design this episode's robot is built to (``design`` unless randomised)."""
        if not self.randomise:
            return design
        return override(design, **{
            "mass": float(rng.uniform(*self.mass)),
            "wheel.traction_friction": float(rng.uniform(*self.traction_friction)),
            "battery.voltage": float(rng.uniform(*self.battery_voltage)),
            "motor.backlash": math.radians(float(rng.uniform(*self.backlash_deg))),
        })


MOVE_FEATURES = ("time", "heading_error", "heading_deviation", "overshoot",
                 "error_after_wait", "missed")
OBSERVATION_HIGH = 100.0  # every feature is clipped to [0, 100]
FAILED_COST = 1000.0  # an experiment the robot could not carry out
# rad; turns smaller than this are left out of the turn features: their error is mostly
# the status packet's whole-degree heading and vision's correction, not the loop
MIN_FEATURE_TURN = math.radians(20.0)


class UbotPidTuning(gymnasium.Env):
    """PID gain search for the U-bot, over the robot's own online tuning protocol.

    ## Description
    One U-bot on the field runs its full firmware behind the simulated Bluetooth link and
    vision. An action is a gain set for the loops of the mode; a step is one tuning
    experiment, run only as a team server can: the gains go to the robot as tuning frames
    (``S``, confirmed by its ``K`` reply), the experiment is step tests (``T``) and the
    Section 4 moves as ordinary command packets, and everything measured comes back as the robot's
    step-test samples (``P``), its status packets and the vision frames
    (``teamserver.tuning_session``). The env never touches the firmware's objects, nor the
    simulator's true poses, so the same experiment can tune a real robot over serial.

    Modes: ``"wheel"`` (the three wheel-speed loops, one shared gain set: same motor
    type), ``"position"`` (x and y, sharing their gains so diagonal moves stay straight,
    and θ), ``"all"`` (all six).

    ## Action space
    ``Box(-1, 1, (n,), float32)``, one entry per gain of the mode (``gain_space.names``), mapped
    linearly, or linearly in log(gain) for kp and the wheel ki, onto ``GAIN_RANGES``:

    | mode | gains (n) |
    | --- | --- |
    | wheel | wheel.kp, wheel.ki, wheel.kff (3) |
    | position | translation.kp, .ki, .kd, heading.kp, .ki, .kd (6) |
    | all | the wheel's three, then the position's six (9) |

    ## Observation space
    ``Box(0, 100, (n,), float32)``, the worst over the experiment's tries of each feature
    (clipped at 100); zeros after ``reset``, before any experiment:

    Blocks, in this order, as the mode runs them (wheel: 6; position: 18; all: 24):

    | block | modes | its six features |
    | --- | --- | --- |
    | wheel steps | wheel, all | step features, worst over every wheel's steps |
    | 0.5 m moves | position, all | move features, worst of the tries |
    | 4 m moves | position, all | move features, worst of the tries |
    | turns | position, all | step features, worst of the heading step tests before moves |

    Step features: rise time (s), overshoot (1), settling time (s), steady-state error (1),
    saturation (1), IAE (s). Move features: time to within 50 mm (s), heading error there
    (rad), heading deviation on the way (rad), overshoot past the goal (m), distance to the
    goal one wait later (m), missed (1: the fraction of tries not within 50 mm in time).

    Step features are fractions of the step (overshoot, steady-state error) or times;
    saturation is the fraction of samples with the loop's output at its limit (duty 1, the
    speed or spin limit). Moves are measured on vision frames, headings from the commanded
    heading, as the paper measured them.

    ## Rewards
    Minus the experiment's cost (``teamserver.tuning_features.TuningCost``, docs/tuning.md): the
    Section 4 cost of the moves (the paper's worst times and heading errors over its
    figures, with a steep price for missing them), plus weighted step-response costs of
    the turns and wheel steps. ``info["terms"]`` holds every term's value.

    ## Starting state
    A fresh robot built to the design with its manufacturing scatter (and the design
    itself drawn, if ``variation`` randomises it),
    boots at ``moves.start`` (wheel mode: the centre spot) with the default firmware gains
    and holds for 1 s while vision fixes arrive.

    ## Episode end
    ``terminated`` after ``experiments_per_episode`` experiments (default 1: tuning as a
    bandit); never truncated.

    ## Arguments
    ``mode``, ``vision`` (a profile name or ``VisionProfile``, default the paper's
    ``"lab"``), ``moves`` (``MoveExperiment``), ``wheels`` (``WheelExperiment``),
    ``cost`` (``TuningCost``), ``variation`` (``RobotVariation``), ``robot``
    (``RobotParams``), ``firmware`` (the ``FirmwareConfig`` the robot boots with),
    ``link`` (``LinkParams``), ``experiments_per_episode``.

    ## Version history
    - v0: first version (before its first release, the moves changed from step tests
      along the field's axes to the Section 4 protocol's command packets in random
      directions, 8 tries of each distance).
    """

    metadata = {"render_modes": []}

    def __init__(self, mode: str = "position", vision: str | VisionProfile = "lab",
                 moves: MoveExperiment | None = None, wheels: WheelExperiment | None = None,
                 cost: TuningCost | None = None, variation: RobotVariation | None = None,
                 robot: RobotParams | None = None, firmware: FirmwareConfig | None = None,
                 link: LinkParams | None = None, experiments_per_episode: int = 1,
                 shaping: bool = False) -> None:
        self.firmware = firmware if firmware is not None else FirmwareConfig()
        self.gain_space = GainSpace(mode, self.firmware.gains, shaping=shaping,
                                    limits=self.firmware.limits)
        self.mode = mode
        self.vision = vision_profile(vision)
        self.moves = moves if moves is not None else MoveExperiment()
        self.wheels = wheels if wheels is not None else WheelExperiment()
        self.cost = cost if cost is not None else TuningCost()
        self.variation = variation if variation is not None else RobotVariation()
        self.robot = robot if robot is not None else RobotParams()
        self.link = link if link is not None else LinkParams()
        if not isinstance(experiments_per_episode, int) or experiments_per_episode < 1:
            raise ParameterError("UbotPidTuning.experiments_per_episode must be an integer "
                                 f">= 1 (got {experiments_per_episode!r})")
        self.experiments_per_episode = experiments_per_episode
        blocks = MODES[mode]
        n_obs = 6 * ("wheel" in blocks) + 18 * ("translation" in blocks)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (len(self.gain_space.names),),
                                                 np.float32)
        self.observation_space = gymnasium.spaces.Box(0.0, OBSERVATION_HIGH, (n_obs,),
                                                      np.float32)
        self.arena: Arena | None = None
        self.session: LinkTuningSession | None = None
        self._experiments = 0
        self._design = self.robot
        self._boot_seed = 0
        self._booted_limits = self.firmware.limits

    # --- gymnasium ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        self._design = self.variation.draw(self.robot, rng)
        self._boot_seed = int(rng.integers(0, 2**63 - 1))
        self._boot(self.firmware)
        self._experiments = 0
        return (np.zeros(self.observation_space.shape, np.float32),
                {"robot": dataclasses.asdict(self.arena.world.robot_params[0])})

    def _boot(self, firmware: FirmwareConfig) -> None:
        """Power the episode's robot up afresh with ``firmware`` (the same robot, the same
        luck): at reset, and when an experiment flashes other set-point shaping."""
        if self.session is not None:
            self.session.close()
        self.arena = Arena([self._design], vision=self.vision, link=self.link,
                           firmware=firmware)
        field = self.arena.world.params.field
        self.arena.reset(poses=[self._start], ball=(0.0, field.half_width),
                         rng=np.random.default_rng(self._boot_seed))
        self.session = LinkTuningSession.for_arena(self.arena)
        self.session.hold(1000)  # the first vision fixes and status packets
        self._booted_limits = firmware.limits

    def step(self, action):
        if self.session is None:
            raise RuntimeError("UbotPidTuning: call reset() before step()")
        values = self.gain_space.values_from_action(action)
        obs, cost, info = self.run_experiment(self.gain_space.gains(values),
                                              self.gain_space.limits(values) or None)
        self._experiments += 1
        return obs, -cost, self._experiments >= self.experiments_per_episode, False, info

    # --- the experiment -------------------------------------------------------------------
    @property
    def _start(self) -> tuple[float, float, float]:
        return self.moves.start if "translation" in MODES[self.mode] else (0.0, 0.0, 0.0)

    def run_experiment(self, gains: Mapping[str, PidGains],
                       limits: Mapping[str, float] | None = None):
        """Send ``gains`` (any of the six loops) to the robot over the link and run the
        mode's experiment: (observation, cost, info). ``limits`` (fields of
        ``controllers.config.Limits``) is set-point shaping to flash first: the robot
        reboots with it, as a reflashed robot would."""
        if self.session is None:
            raise RuntimeError("UbotPidTuning: call reset() before run_experiment()")
        unknown = set(gains) - set(LOOP_NAMES)
        if unknown:
            raise ValueError(f"unknown loops {sorted(unknown)}")
        if limits:
            wanted = dataclasses.replace(self.firmware.limits, **limits)
            if wanted != self._booted_limits:
                self._boot(dataclasses.replace(self.firmware, limits=wanted))
        session = self.session
        frames_before = session.frames_sent
        blocks = MODES[self.mode]
        features: list[np.ndarray] = []
        terms: dict[str, float] = {}
        info: dict = {"gains": {loop: dataclasses.asdict(g) for loop, g in gains.items()},
                      "limits": dataclasses.asdict(self._booted_limits)}
        try:
            for loop, g in gains.items():
                session.set_gains(loop, g)
            session.go_to(self._start, 500)
            if "wheel" in blocks:
                worst = self._wheel_steps(gains)
                weight = 1.0 if self.mode == "wheel" else self.cost.wheel_weight
                terms.update({f"wheel.{k}": weight * v
                              for k, v in self.cost.wheel_step.terms(worst).items()})
                features.append(worst.as_array())
                info["wheel"] = dataclasses.asdict(worst)
            if "translation" in blocks:
                if "wheel" in blocks:  # the wheel steps spun the robot: back to the start
                    session.go_to(self._start, int(1000 * self.moves.settle))
                outcomes, turns = self._moves(gains)
                m = self.moves
                long_from = (m.short_distance + m.long_distance) / 2
                summary = MoveSummary.of(outcomes, m.short_timeout, m.long_timeout, long_from)
                terms.update({f"section4.{k}": v
                              for k, v in self.cost.section4.terms(summary).items()})
                worst_turn = StepFeatures.worst(turns)
                terms.update({f"heading.{k}": self.cost.heading_weight * v
                              for k, v in self.cost.heading_step.terms(worst_turn).items()})
                features.append(_worst_moves([o for o in outcomes if o.distance < long_from],
                                             m.short_timeout))
                features.append(_worst_moves([o for o in outcomes if o.distance >= long_from],
                                             m.long_timeout))
                features.append(worst_turn.as_array())
                info["summary"] = dataclasses.asdict(summary)
                info["meets_paper"] = summary.meets_paper
                info["moves"] = [dataclasses.asdict(o) for o in outcomes]
        except TuningLinkError as error:  # the robot stopped answering: score it, go on
            info["failure"] = str(error)
            return (np.full(self.observation_space.shape, OBSERVATION_HIGH, np.float32),
                    FAILED_COST, info)
        obs = np.clip(np.concatenate(features), 0.0, OBSERVATION_HIGH).astype(np.float32)
        info["terms"] = terms
        info["cost"] = float(sum(terms.values()))
        info["tuning_frames_sent"] = session.frames_sent - frames_before
        return obs, info["cost"], info

    def _limit(self, loop: str, gains: Mapping[str, PidGains]) -> float:
        g = gains.get(loop, self.firmware.gains.of(loop))
        limits = self._booted_limits
        if loop == "th":
            return min(g.output_limit, limits.max_spin)
        return min(g.output_limit, limits.max_speed) if loop in ("x", "y") else g.output_limit

    def _wheel_steps(self, gains: Mapping[str, PidGains]) -> StepFeatures:
        w = self.wheels
        responses = self.session.wheel_steps(w.amplitudes, w.duration, int(1000 * w.rest))
        return StepFeatures.worst([step_features(*r.columns(), self._limit(r.loop, gains))
                                   for r in responses])

    def _moves(self, gains: Mapping[str, PidGains]):
        m, session = self.moves, self.session
        outcomes: list[MoveOutcome] = []
        turns: list[StepFeatures] = []
        th_limit = self._limit("th", gains)
        for distance, direction, offset in m.plan(self.np_random):
            heading = math.remainder(direction + math.radians(offset), 2 * math.pi)
            cx, cy = math.cos(direction) * distance / 2, math.sin(direction) * distance / 2
            turn = session.turn_to(heading, m.turn)
            if turn is not None and abs(turn.amplitude) >= MIN_FEATURE_TURN:
                turns.append(step_features(*turn.columns(), th_limit))
            session.drive_to((-cx, -cy, heading), int(1000 * m.settle))
            short = distance < (m.short_distance + m.long_distance) / 2
            outcomes.append(session.move((cx, cy, heading),
                                         m.short_timeout if short else m.long_timeout, m.wait))
        if not turns:  # every move began facing its way: nothing to say about turning
            turns.append(StepFeatures(0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        return outcomes, turns


def _worst_moves(outcomes: list[MoveOutcome], timeout: float) -> np.ndarray:
    return np.array([
        max(o.time if o.time is not None else timeout for o in outcomes),
        *(max(getattr(o, name) for o in outcomes) for name in MOVE_FEATURES[1:-1]),
        float(np.mean([o.time is None for o in outcomes])),
    ])
