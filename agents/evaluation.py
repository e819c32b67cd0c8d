"""Evaluating one team policy against another: the tally of its matches and how sure we are.

Policy A (the one under test) plays policy B (the opponent) ``N`` times, in
pairs: matches ``2j`` and ``2j + 1`` use the same seed ``seed0 + j``
(:func:`seed_of`), so the same start, with A blue in the first and yellow in
the second (:func:`colour_of_a`); what luck a start gives one side it gives
the other in the twin match. With ``N`` odd the last match is unpaired (A
blue). Everything is counted from A's side.

The statistics are pure functions:

- :func:`wilson_interval`: the Wilson score interval of a proportion; the
  successes may be fractional, as when a draw counts as half a win.
- :func:`bootstrap_interval`: a seeded bootstrap (BCa) interval of a mean,
  here the mean goal difference.
- :func:`summarise` turns :class:`MatchRecord` s into an
  :class:`EvaluationSummary` (wins, draws, losses, goals, rates and their
  intervals, the split by A's colour); :func:`markdown_table` prints it.

The bar a trained policy must clear (:attr:`EvaluationSummary.beats_opponent`):
over at least ``BAR_MIN_MATCHES`` matches, the lower bound of the Wilson 95 %
interval of its score rate ``(W + D/2) / N`` is above one half.

``agents.evaluation_matches`` plays the matches; ``ubot_cli/evaluate.py`` writes what these
functions say.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from statistics import NormalDist

import numpy as np

from agents.team import MatchResult
from ubot_env.referee import TEAMS

BAR_MIN_MATCHES = 200  # matches the bar needs before it can be met (the issue's)
BAR_CONFIDENCE = 0.95  # the bar's interval, whatever confidence the summary reports
RESULTS = ("win", "draw", "loss")


# --- statistics -------------------------------------------------------------------------------
def _check_confidence(confidence: float) -> None:
    if not (isinstance(confidence, int | float) and 0.0 < confidence < 1.0):
        raise ValueError(f"confidence must be a number strictly between 0 and 1 "
                         f"(got {confidence!r})")


def wilson_interval(successes: float, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval ``(low, high)`` of the proportion ``successes / n``.

    ``successes`` may be fractional (a draw counted as half a win); the interval
    then is that of a proportion with the same point estimate and ``n``.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n <= 0:
        raise ValueError(f"wilson_interval n (trials) must be an integer >= 1 (got {n!r})")
    if (isinstance(successes, bool) or not isinstance(successes, int | float | np.number)
            or not 0.0 <= successes <= n):
        raise ValueError(f"wilson_interval successes must be a number in [0, n={n}] "
                         f"(got {successes!r})")
    _check_confidence(confidence)
    z = NormalDist().inv_cdf(0.5 + confidence / 2.0)
    p = successes / n
    z2n = z * z / n
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z * math.sqrt(p * (1.0 - p) / n + z2n / (4.0 * n)) / (1.0 + z2n)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def bootstrap_interval(values: Sequence[float], confidence: float = 0.95,
                       resamples: int = 10_000, seed: int = 0) -> tuple[float, float]:
    """A bootstrap interval ``(low, high)`` of the mean of ``values`` (scipy's BCa, seeded).

    All values equal: ``(v, v)`` (the bootstrap has nothing to resample). Where
    BCa cannot be computed (a degenerate bootstrap distribution), the percentile
    interval is returned instead.
    """
    data = np.asarray(values, dtype=float)
    if data.ndim != 1 or data.size == 0:
        raise ValueError(f"bootstrap_interval values must be a non-empty 1-D sequence "
                         f"(got shape {data.shape})")
    if not np.all(np.isfinite(data)):
        raise ValueError("bootstrap_interval values must all be finite")
    _check_confidence(confidence)
    if isinstance(resamples, bool) or not isinstance(resamples, int) or resamples < 1:
        raise ValueError(f"bootstrap_interval resamples must be an integer >= 1 "
                         f"(got {resamples!r})")
    if np.all(data == data[0]):
        return float(data[0]), float(data[0])
    from scipy import stats  # the ``tune`` extra; only evaluation needs it here

    for method in ("BCa", "percentile"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", stats.DegenerateDataWarning)
            result = stats.bootstrap((data,), np.mean, confidence_level=confidence,
                                     n_resamples=resamples, batch=1000, method=method,
                                     rng=np.random.default_rng(seed))
        low, high = result.confidence_interval
        if math.isfinite(low) and math.isfinite(high):
            return float(low), float(high)
    raise ValueError(f"bootstrap_interval: no finite interval from {data.size} values")


def colour_of_a(index: int) -> str:
    """The colour A plays in match ``index``: blue in even matches, yellow in odd ones."""
    return TEAMS[index % 2]


def seed_of(index: int, seed0: int) -> int:
    """The seed of match ``index``: ``seed0 + index // 2``, so that matches ``2j`` and
    ``2j + 1`` start alike, A's colour swapped (:func:`colour_of_a`)."""
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        raise ValueError(f"match index must be an integer >= 0 (got {index!r})")
    return seed0 + index // 2


# --- records and their tally ------------------------------------------------------------------
@dataclass(frozen=True)
class MatchRecord:
    """One evaluation match, from policy A's side."""

    index: int  # match number, 0..N-1
    seed: int  # the env's seed, shared with its colour-swapped twin (seed_of)
    colour: str  # the colour A played: "blue" or "yellow"
    score: tuple[int, int]  # (blue, yellow)
    match_time_s: float  # s of match time played

    def __post_init__(self) -> None:
        if self.colour not in TEAMS:
            raise ValueError(f"MatchRecord colour must be one of {TEAMS} (got {self.colour!r})")

    @classmethod
    def of(cls, index: int, colour: str, result: MatchResult) -> MatchRecord:
        blue, yellow = result.score
        return cls(index, result.seed, colour, (int(blue), int(yellow)), result.match_time_s)

    @property
    def goals_for(self) -> int:
        return self.score[TEAMS.index(self.colour)]

    @property
    def goals_against(self) -> int:
        return self.score[1 - TEAMS.index(self.colour)]

    @property
    def goal_difference(self) -> int:
        return self.goals_for - self.goals_against

    @property
    def result(self) -> str:
        """``"win"``, ``"draw"`` or ``"loss"`` for A."""
        difference = self.goal_difference
        return "win" if difference > 0 else "loss" if difference < 0 else "draw"

    def to_dict(self) -> dict:
        return {**asdict(self), "score": list(self.score), "goals_for": self.goals_for,
                "goals_against": self.goals_against, "result": self.result}

    @classmethod
    def from_dict(cls, data: dict) -> MatchRecord:
        return cls(data["index"], data["seed"], data["colour"], tuple(data["score"]),
                   data["match_time_s"])


@dataclass(frozen=True)
class Tally:
    """Wins, draws, losses and goals of A over some matches."""

    matches: int = 0
    wins: int = 0
    draws: int = 0
    losses: int = 0
    goals_for: int = 0
    goals_against: int = 0

    def __post_init__(self) -> None:
        if self.wins + self.draws + self.losses != self.matches:
            raise ValueError(f"Tally wins + draws + losses ({self.wins} + {self.draws} + "
                             f"{self.losses}) must equal matches ({self.matches})")

    @classmethod
    def of(cls, records: Iterable[MatchRecord]) -> Tally:
        records = list(records)
        results = [r.result for r in records]
        return cls(len(records), results.count("win"), results.count("draw"),
                   results.count("loss"), sum(r.goals_for for r in records),
                   sum(r.goals_against for r in records))

    def __add__(self, other: Tally) -> Tally:
        return Tally(*(a + b for a, b in zip(asdict(self).values(), asdict(other).values(),
                                             strict=True)))

    def _per_match(self, value: float) -> float | None:
        return value / self.matches if self.matches else None

    @property
    def win_rate(self) -> float | None:
        """W / N (None without matches)."""
        return self._per_match(self.wins)

    @property
    def score_rate(self) -> float | None:
        """(W + D/2) / N: a draw counts as half a win (None without matches)."""
        return self._per_match(self.wins + self.draws / 2.0)

    @property
    def goals_for_per_match(self) -> float | None:
        return self._per_match(self.goals_for)

    @property
    def goals_against_per_match(self) -> float | None:
        return self._per_match(self.goals_against)

    @property
    def goal_difference_mean(self) -> float | None:
        return self._per_match(self.goals_for - self.goals_against)

    def to_dict(self) -> dict:
        return {**asdict(self), "win_rate": self.win_rate, "score_rate": self.score_rate,
                "goals_for_per_match": self.goals_for_per_match,
                "goals_against_per_match": self.goals_against_per_match,
                "goal_difference_mean": self.goal_difference_mean}

    @classmethod
    def from_dict(cls, data: dict) -> Tally:
        return cls(**{name: data[name] for name in asdict(cls())})


@dataclass(frozen=True)
class EvaluationSummary:
    """What N matches say about A against B; rates and intervals are derived."""

    as_blue: Tally
    as_yellow: Tally
    goal_difference_interval: tuple[float, float]  # bootstrap interval of the mean, goals
    confidence: float = 0.95
    bootstrap_resamples: int = 10_000
    bootstrap_seed: int = 0

    @property
    def overall(self) -> Tally:
        return self.as_blue + self.as_yellow

    def by_colour(self, colour: str) -> Tally:
        if colour not in TEAMS:
            raise ValueError(f"colour must be one of {TEAMS} (got {colour!r})")
        return self.as_blue if colour == "blue" else self.as_yellow

    @property
    def win_interval(self) -> tuple[float, float]:
        """Wilson interval of W / N at ``confidence``."""
        return wilson_interval(self.overall.wins, self.overall.matches, self.confidence)

    @property
    def score_interval(self) -> tuple[float, float]:
        """Wilson interval of (W + D/2) / N at ``confidence``."""
        overall = self.overall
        return wilson_interval(overall.wins + overall.draws / 2.0, overall.matches,
                               self.confidence)

    @property
    def bar_lower_bound(self) -> float:
        """Lower bound of the score rate's Wilson interval at the bar's 95 %."""
        overall = self.overall
        return wilson_interval(overall.wins + overall.draws / 2.0, overall.matches,
                               BAR_CONFIDENCE)[0]

    @property
    def beats_opponent(self) -> bool:
        """The bar: at least ``BAR_MIN_MATCHES`` matches and a score-rate lower bound (95 %)
        above one half."""
        return self.overall.matches >= BAR_MIN_MATCHES and self.bar_lower_bound > 0.5

    def to_dict(self) -> dict:
        """Everything, derived values included, as plain JSON types."""
        return {**self.overall.to_dict(),
                "win_interval": list(self.win_interval),
                "score_interval": list(self.score_interval),
                "goal_difference_interval": list(self.goal_difference_interval),
                "confidence": self.confidence,
                "bootstrap_resamples": self.bootstrap_resamples,
                "bootstrap_seed": self.bootstrap_seed,
                "by_colour": {"blue": self.as_blue.to_dict(), "yellow": self.as_yellow.to_dict()},
                "bar": {"min_matches": BAR_MIN_MATCHES, "confidence": BAR_CONFIDENCE,
                        "score_rate_lower_bound": self.bar_lower_bound,
                        "beats_opponent": self.beats_opponent}}

    @classmethod
    def from_dict(cls, data: dict) -> EvaluationSummary:
        """The summary back from :meth:`to_dict` (derived values are recomputed)."""
        colours = data["by_colour"]
        return cls(Tally.from_dict(colours["blue"]), Tally.from_dict(colours["yellow"]),
                   tuple(data["goal_difference_interval"]), data["confidence"],
                   data["bootstrap_resamples"], data["bootstrap_seed"])


def summarise(records: Sequence[MatchRecord], confidence: float = 0.95,
              resamples: int = 10_000, seed: int = 0) -> EvaluationSummary:
    """Tally ``records`` and bound the mean goal difference (bootstrap, ``seed``)."""
    if not records:
        raise ValueError("summarise needs at least one match record")
    _check_confidence(confidence)
    interval = bootstrap_interval([r.goal_difference for r in records], confidence,
                                  resamples, seed)
    return EvaluationSummary(Tally.of(r for r in records if r.colour == "blue"),
                             Tally.of(r for r in records if r.colour == "yellow"),
                             interval, confidence, resamples, seed)


def _percent(rate: float | None) -> str:
    return "–" if rate is None else f"{100.0 * rate:.1f} %"


def _goals(value: float | None) -> str:
    return "–" if value is None else f"{value:+.2f}"


def markdown_table(summary: EvaluationSummary, label_a: str, label_b: str) -> str:
    """The summary as markdown: the W/D/L table (overall and by A's colour), the rates
    with their intervals, and whether the bar is met."""
    level = f"{100.0 * summary.confidence:g} %"
    lines = [f"**{label_a}** vs **{label_b}**, from {label_a}'s side",
             "",
             "| A plays | matches | W | D | L | goals for | goals against | win rate "
             "| score rate (D = ½) |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for name, tally in (("either", summary.overall), ("blue", summary.as_blue),
                        ("yellow", summary.as_yellow)):
        lines.append(f"| {name} | {tally.matches} | {tally.wins} | {tally.draws} | "
                     f"{tally.losses} | {tally.goals_for} | {tally.goals_against} | "
                     f"{_percent(tally.win_rate)} | {_percent(tally.score_rate)} |")
    overall = summary.overall
    (w_low, w_high), (s_low, s_high) = summary.win_interval, summary.score_interval
    d_low, d_high = summary.goal_difference_interval
    lines += ["",
              f"| statistic | value | {level} interval |",
              "| --- | ---: | ---: |",
              f"| win rate W/N | {_percent(overall.win_rate)} | "
              f"{_percent(w_low)} – {_percent(w_high)} (Wilson) |",
              f"| score rate (W + D/2)/N | {_percent(overall.score_rate)} | "
              f"{_percent(s_low)} – {_percent(s_high)} (Wilson) |",
              f"| mean goal difference | {_goals(overall.goal_difference_mean)} | "
              f"{_goals(d_low)} – {_goals(d_high)} (bootstrap, "
              f"{summary.bootstrap_resamples} resamples) |",
              f"| goals for / against per match | {overall.goals_for_per_match:.2f} / "
              f"{overall.goals_against_per_match:.2f} | |",
              "",
              f"Bar (score-rate lower bound at {100 * BAR_CONFIDENCE:g} % above 50 % over "
              f"≥ {BAR_MIN_MATCHES} matches): **{'met' if summary.beats_opponent else 'not met'}**"
              f" (lower bound {_percent(summary.bar_lower_bound)}, {overall.matches} matches)"]
    return "\n".join(lines) + "\n"
