"""What a PID tuning experiment measures, and what it costs: step-response features, the
Section 4 moves' figures, and the documented cost that mixes them.

Everything here is pure arithmetic on measurements, in SI units (s, m, rad), so the same
functions score a step response the robot streamed back over its link, a move measured
from vision frames by a team server, and the Section 4 reproduction's moves measured on
the truth (``MoveOutcome.from_trial``). Each cost term is normalised so that 1.0 means
"as bad as the reference" (the paper's figure for the Section 4 terms), and its value is
kept by name so a user can see why one gain set beat another.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from controllers.param_checks import require_non_negative, require_positive, require_range

# The paper's Section 4 figures (worst of 20 tries), SI units.
PAPER_SHORT_TIME = 1.7  # s; 0.5 m move to within 50 mm
PAPER_SHORT_HEADING = math.radians(3.0)  # rad; heading error of the 0.5 m move
PAPER_LONG_TIME = 4.2  # s; 4 m move to within 50 mm
PAPER_LONG_HEADING = math.radians(5.0)  # rad; heading error of the 4 m move
REACH_RADIUS = 0.05  # m; the paper's "within 50 mm of the destination"


# --- step responses ---------------------------------------------------------------------


@dataclass(frozen=True)
class StepFeatures:
    """Features of one step response, normalised by the step where that makes sense."""

    rise_time: float  # s, from 10 % to 90 % of the step (the window, if never at 90 %)
    overshoot: float  # fraction of the step beyond the set point
    settling_time: float  # s, until the response stays within ±band of the set point
    steady_state_error: float  # fraction of the step, mean |error| over the window's last 20 %
    saturation: float  # fraction of samples with the output at its limit
    iae: float  # s, integral of |error| / |step| over the window

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, f.name) for f in fields(self)])

    @classmethod
    def worst(cls, many: Sequence[StepFeatures]) -> StepFeatures:
        """Each feature's worst (largest) value over several responses."""
        if not many:
            raise ValueError("StepFeatures.worst needs at least one response")
        return cls(*np.max([f.as_array() for f in many], axis=0).tolist())


STEP_FEATURE_NAMES = tuple(f.name for f in fields(StepFeatures))


def step_features(t: Sequence[float], setpoint: Sequence[float], measurement: Sequence[float],
                  output: Sequence[float], output_limit: float, band: float = 0.05,
                  sample_period: float = 0.02) -> StepFeatures:
    """Features of a step from the first measurement to the final set point.

    ``t`` (s since the step), set point, measurement and controller output are the columns
    of a step test (``StepResponse.columns()``); ``output_limit`` is where the output
    saturates (duty 1, or the robot's speed limit). Times are interpolated between samples.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(measurement, dtype=float)
    u = np.asarray(output, dtype=float)
    if len(t) < 2 or len(y) != len(t) or len(u) != len(t) or len(setpoint) != len(t):
        raise ValueError("step_features needs at least two samples of each column")
    step = float(setpoint[-1]) - y[0]
    if abs(step) < 1e-9:
        raise ValueError("step_features: the step has no amplitude")
    r = (y - y[0]) / step  # 0 at the start, 1 on the set point
    window = t[-1] + sample_period
    error = np.abs(1.0 - r)
    outside = np.nonzero(error > band)[0]
    if len(outside) == 0:
        settling = 0.0
    elif outside[-1] == len(r) - 1:
        settling = window
    else:
        settling = float(t[outside[-1] + 1])
    tail = error[int(0.8 * len(r)):]
    return StepFeatures(
        rise_time=_crossing(t, r, 0.9, window) - _crossing(t, r, 0.1, window),
        overshoot=max(0.0, float(r.max()) - 1.0),
        settling_time=settling,
        steady_state_error=float(tail.mean()),
        saturation=float(np.mean(np.abs(u) >= 0.99 * output_limit)),
        iae=float(error.sum() * sample_period),
    )


def _crossing(t: np.ndarray, r: np.ndarray, level: float, never: float) -> float:
    """The first time r reaches level, interpolated between samples; ``never`` if it doesn't."""
    above = np.nonzero(r >= level)[0]
    if len(above) == 0:
        return never
    k = int(above[0])
    if k == 0:
        return float(t[0])
    r0, r1 = r[k - 1], r[k]
    return float(t[k - 1] + (t[k] - t[k - 1]) * (level - r0) / (r1 - r0))


@dataclass(frozen=True)
class StepCost:
    """Cost of a step response: each feature over its reference, weighted (all ours).

    cost = iae·IAE/iae_ref + overshoot·OS/overshoot_ref + settling·Ts/settling_ref
           + steady_state·SSE/steady_state_ref + saturation·(fraction saturated)
    """

    iae_reference: float  # s
    settling_reference: float  # s
    overshoot_reference: float = 0.10  # fraction; 10 % overshoot costs one unit
    steady_state_reference: float = 0.02  # fraction; 2 % left at the end costs one unit
    iae: float = 1.0  # weights, 1
    overshoot: float = 1.0
    settling: float = 0.5
    steady_state: float = 1.0
    saturation: float = 0.5

    def __post_init__(self) -> None:
        require_positive(self, "iae_reference", "settling_reference", "overshoot_reference",
                         "steady_state_reference")
        require_non_negative(self, "iae", "overshoot", "settling", "steady_state", "saturation")

    def terms(self, f: StepFeatures) -> dict[str, float]:
        return {
            "iae": self.iae * f.iae / self.iae_reference,
            "overshoot": self.overshoot * f.overshoot / self.overshoot_reference,
            "settling": self.settling * f.settling_time / self.settling_reference,
            "steady_state": self.steady_state * f.steady_state_error
            / self.steady_state_reference,
            "saturation": self.saturation * f.saturation,
        }


# References (ours): what a good loop of each kind does. A wheel (time constant ≈ 0.13 s,
# docs/tuning.md) can follow a step with IAE ≈ 0.05 s and settle within 0.2 s; a 45–180°
# turn, limited to 5 rad/s and 10 rad/s², with IAE ≈ 0.3 s and settle within 0.8 s. The
# default gains score worse (a wheel step's slow integrator tail; lab vision's late heading
# corrections during turns), which is what the search is for.
WHEEL_STEP_COST = StepCost(iae_reference=0.05, settling_reference=0.2)
HEADING_STEP_COST = StepCost(iae_reference=0.3, settling_reference=0.8)


# --- the Section 4 moves ----------------------------------------------------------------


@dataclass(frozen=True)
class MoveOutcome:
    """One Section 4 move, however it was measured (vision frames, or the truth)."""

    distance: float  # m
    time: float | None  # s from the command to within 50 mm; None: not within the timeout
    heading_error: float  # rad, |heading − commanded| when it got there (at the end if never)
    heading_deviation: float  # rad, the largest |heading − commanded| during the move
    overshoot: float  # m, the farthest past the goal along the direction of motion
    error_after_wait: float  # m from the goal one wait after getting there (or at the end)
    saturation: float = 0.0  # fraction of the move's samples with the loop's output at a limit

    @classmethod
    def from_trial(cls, trial) -> MoveOutcome:
        """From a ``ubot_env.section4.MoveTrial`` (truth-measured, degrees inside)."""
        heading = trial.heading_error_deg
        after = trial.error_after_wait
        return cls(trial.distance, trial.reached_s,
                   math.radians(abs(heading)) if heading is not None else math.pi,
                   math.radians(trial.max_heading_deviation_deg), math.nan,
                   after if after is not None else math.inf)


@dataclass(frozen=True)
class MoveSummary:
    """The worst of several tries, as the paper reports them; a missed try counts its
    timeout as its time."""

    short_time: float  # s
    short_heading: float  # rad
    long_time: float  # s
    long_heading: float  # rad
    heading_deviation: float  # rad, worst during any move
    wait_error: float  # m, worst one wait after getting there
    short_reached: int
    long_reached: int
    short_tries: int
    long_tries: int

    @classmethod
    def of(cls, outcomes: Sequence[MoveOutcome], short_timeout: float,
           long_timeout: float, long_from: float = 2.0) -> MoveSummary:
        """Moves shorter than ``long_from`` (m) are the 0.5 m kind, the others the 4 m kind."""
        short = [o for o in outcomes if o.distance < long_from]
        long = [o for o in outcomes if o.distance >= long_from]
        if not short or not long:
            raise ValueError("MoveSummary needs both short and long moves")

        def worst_time(moves, timeout):
            return max(o.time if o.time is not None else timeout for o in moves)

        return cls(
            short_time=worst_time(short, short_timeout),
            short_heading=max(o.heading_error for o in short),
            long_time=worst_time(long, long_timeout),
            long_heading=max(o.heading_error for o in long),
            heading_deviation=max(o.heading_deviation for o in outcomes),
            wait_error=max(o.error_after_wait for o in outcomes),
            short_reached=sum(o.time is not None for o in short),
            long_reached=sum(o.time is not None for o in long),
            short_tries=len(short), long_tries=len(long),
        )

    @property
    def meets_paper(self) -> bool:
        """Every try reached, within the paper's times and heading errors."""
        return (self.short_reached == self.short_tries and self.long_reached == self.long_tries
                and self.short_time <= PAPER_SHORT_TIME and self.long_time <= PAPER_LONG_TIME
                and self.short_heading < PAPER_SHORT_HEADING
                and self.long_heading < PAPER_LONG_HEADING)


@dataclass(frozen=True)
class Section4Cost:
    """The Section 4 cost: the paper's four figures over the paper's values, plus how the
    robot behaves on the way and after, plus a steep price for missing the paper's targets.

    cost = short_time·T₀.₅/1.7 s + long_time·T₄/4.2 s + short_heading·H₀.₅/3°
           + long_heading·H₄/5° + heading_on_the_way·Hmax/5° + wait·E₁ₛ/50 mm
           + over_target·Σ max(0, figure/paper − 1) over the four paper figures

    where T and H are the worst time to within 50 mm and heading error there, Hmax the worst
    heading deviation during any move, and E₁ₛ the worst distance to the goal one second
    after getting there (the paper: the robot "repositions further").
    """

    short_time: float = 1.0  # weights, 1
    long_time: float = 1.0
    short_heading: float = 0.5
    long_heading: float = 0.5
    heading_on_the_way: float = 0.25  # ours: a robot that wanders mid-move is a worse robot
    wait: float = 0.25  # ours: overshooting through the 50 mm circle is no win
    over_target: float = 5.0  # ours: a gain set that misses the paper's targets loses

    def __post_init__(self) -> None:
        require_non_negative(self, *(f.name for f in fields(self)))

    def terms(self, s: MoveSummary) -> dict[str, float]:
        ratios = (s.short_time / PAPER_SHORT_TIME, s.long_time / PAPER_LONG_TIME,
                  s.short_heading / PAPER_SHORT_HEADING, s.long_heading / PAPER_LONG_HEADING)
        return {
            "short_time": self.short_time * ratios[0],
            "long_time": self.long_time * ratios[1],
            "short_heading": self.short_heading * ratios[2],
            "long_heading": self.long_heading * ratios[3],
            "heading_on_the_way": self.heading_on_the_way * s.heading_deviation
            / PAPER_LONG_HEADING,
            "wait": self.wait * min(s.wait_error, 1.0) / REACH_RADIUS,
            "over_target": self.over_target * sum(max(0.0, r - 1.0) for r in ratios),
        }

    def __call__(self, s: MoveSummary) -> float:
        return sum(self.terms(s).values())


@dataclass(frozen=True)
class TuningCost:
    """The env's cost: the parts each mode runs, weighted.

    - ``wheel`` mode: the worst wheel step's ``wheel_step`` cost.
    - ``position`` mode: the Section 4 cost of the moves, plus ``heading_weight`` times the
      worst turn's ``heading_step`` cost (the turns between moves are heading step tests).
    - ``all``: the position cost plus ``wheel_weight`` times the wheel cost.
    """

    section4: Section4Cost = Section4Cost()
    wheel_step: StepCost = WHEEL_STEP_COST
    heading_step: StepCost = HEADING_STEP_COST
    heading_weight: float = 0.25  # 1; ours: turning well matters less than the paper's moves
    wheel_weight: float = 0.25  # 1; ours, in "all" mode: the moves already judge the wheels

    def __post_init__(self) -> None:
        require_range(self, "heading_weight", 0.0, 100.0)
        require_range(self, "wheel_weight", 0.0, 100.0)
