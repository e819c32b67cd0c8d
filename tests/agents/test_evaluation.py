"""The evaluation statistics on known inputs: Wilson and bootstrap intervals, paired seeds and
colours, the tally of hand-made matches (with the split by colour), the bar, JSON and
markdown."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

from agents.evaluation import (
    BAR_MIN_MATCHES,
    EvaluationSummary,
    MatchRecord,
    Tally,
    bootstrap_interval,
    colour_of_a,
    markdown_table,
    seed_of,
    summarise,
    wilson_interval,
)
from agents.team import MatchResult


def record(index: int, colour: str, goals_for: int, goals_against: int) -> MatchRecord:
    score = (goals_for, goals_against) if colour == "blue" else (goals_against, goals_for)
    return MatchRecord(index, 100 + index, colour, score, 120.0)


def records_with(wins: int, draws: int, losses: int) -> list[MatchRecord]:
    """Matches in the order win..., draw..., loss..., A's colour alternating."""
    outcomes = [(2, 0)] * wins + [(1, 1)] * draws + [(0, 1)] * losses
    return [record(i, colour_of_a(i), f, a) for i, (f, a) in enumerate(outcomes)]


# --- Wilson ---------------------------------------------------------------------------------
@pytest.mark.parametrize(("successes", "n", "expected"), [
    (0, 10, (0.0, 0.2775)),
    (10, 10, (0.7225, 1.0)),
    (50, 100, (0.4038, 0.5962)),
    (1, 1, (0.2065, 1.0)),
])
def test_wilson_interval_known_values(successes, n, expected) -> None:
    assert wilson_interval(successes, n) == pytest.approx(expected, abs=1e-4)


def test_wilson_interval_is_exact_at_the_ends() -> None:
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0


@pytest.mark.parametrize("confidence", [0.8, 0.95, 0.99])
@pytest.mark.parametrize(("k", "n"), [(0, 7), (3, 7), (7, 7), (13, 40), (120, 200), (199, 200)])
def test_wilson_interval_matches_scipy(k, n, confidence) -> None:
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    assert wilson_interval(k, n, confidence) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_fractional_successes_sit_between_their_integer_neighbours() -> None:
    low5, high5 = wilson_interval(5, 10)
    low55, high55 = wilson_interval(5.5, 10)
    low6, high6 = wilson_interval(6, 10)
    assert low5 < low55 < low6 and high5 < high55 < high6
    # 100 draws count as 50 wins of 100
    assert wilson_interval(100 / 2, 100) == wilson_interval(50, 100)


def test_wider_confidence_gives_a_wider_interval() -> None:
    low90, high90 = wilson_interval(30, 50, 0.90)
    low99, high99 = wilson_interval(30, 50, 0.99)
    assert low99 < low90 < 0.6 < high90 < high99


@pytest.mark.parametrize(("successes", "n", "confidence", "named"), [
    (0, 0, 0.95, "n"), (1, -3, 0.95, "n"), (1, 2.5, 0.95, "n"), (1, True, 0.95, "n"),
    (-1, 10, 0.95, "successes"), (10.5, 10, 0.95, "successes"),
    (float("nan"), 10, 0.95, "successes"), ("3", 10, 0.95, "successes"),
    (3, 10, 0.0, "confidence"), (3, 10, 1.0, "confidence"), (3, 10, 95, "confidence"),
])
def test_wilson_interval_refuses_bad_input_naming_it(successes, n, confidence, named) -> None:
    with pytest.raises(ValueError, match=named):
        wilson_interval(successes, n, confidence)


# --- bootstrap ------------------------------------------------------------------------------
@pytest.mark.parametrize("values", [[2, 2, 2, 2], [-1], [0.5] * 200])
def test_bootstrap_of_constant_data_is_that_constant(values) -> None:
    assert bootstrap_interval(values) == (values[0], values[0])


def test_bootstrap_interval_has_the_width_of_normal_theory() -> None:
    values = np.random.default_rng(7).normal(1.0, 1.0, 400)  # standard error 0.05
    low, high = bootstrap_interval(values, 0.95, 5000, seed=3)
    assert low < values.mean() < high
    assert high - low == pytest.approx(2 * 1.96 * values.std(ddof=1) / 20, rel=0.15)


def test_bootstrap_interval_covers_the_true_mean_95_percent_of_the_time() -> None:
    rng = np.random.default_rng(1)
    # goal-difference-like data: integers, skewed, true mean 0.6
    samples = rng.poisson(1.2, (200, 60)) - rng.poisson(0.6, (200, 60))
    covered = [low < 0.6 < high for low, high in
               (bootstrap_interval(s, 0.95, 1000, seed=i) for i, s in enumerate(samples))]
    assert 0.90 <= np.mean(covered) <= 0.99


def test_bootstrap_interval_is_seeded() -> None:
    values = [1, -2, 0, 3, 1, 1, 0, -1, 2, 4]
    first = bootstrap_interval(values, 0.95, 2000, seed=11)
    assert bootstrap_interval(values, 0.95, 2000, seed=11) == first
    assert bootstrap_interval(values, 0.95, 2000, seed=12) != first
    assert first[0] < np.mean(values) < first[1]


def test_bootstrap_interval_of_nearly_constant_data_is_finite() -> None:
    low, high = bootstrap_interval([0] * 199 + [1], 0.95, 2000, seed=0)
    assert 0.0 <= low <= 0.005 <= high <= 0.03


@pytest.mark.parametrize(("values", "kwargs", "named"), [
    ([], {}, "non-empty"), ([[1, 2], [3, 4]], {}, "1-D"), ([1.0, float("inf")], {}, "finite"),
    ([1, 2], {"confidence": 1.5}, "confidence"), ([1, 2], {"resamples": 0}, "resamples"),
])
def test_bootstrap_interval_refuses_bad_input_naming_it(values, kwargs, named) -> None:
    with pytest.raises(ValueError, match=named):
        bootstrap_interval(values, **kwargs)


# --- records and their tally ----------------------------------------------------------------
def test_a_record_counts_goals_from_as_side() -> None:
    as_blue, as_yellow = record(0, "blue", 3, 1), record(1, "yellow", 0, 2)
    assert as_blue.score == (3, 1) and as_yellow.score == (2, 0)
    assert (as_blue.goals_for, as_blue.goals_against, as_blue.result) == (3, 1, "win")
    assert (as_yellow.goals_for, as_yellow.goals_against, as_yellow.result) == (0, 2, "loss")
    assert record(2, "yellow", 1, 1).result == "draw"
    assert as_yellow.goal_difference == -2


def test_a_record_from_a_match_result() -> None:
    played = MatchRecord.of(5, "yellow", MatchResult(seed=17, score=(1, 4), match_time_s=60.0))
    assert played == MatchRecord(5, 17, "yellow", (1, 4), 60.0)
    assert played.goals_for == 4


def test_a_record_refuses_an_unknown_colour() -> None:
    with pytest.raises(ValueError, match="colour"):
        MatchRecord(0, 0, "red", (0, 0), 1.0)


def test_colours_alternate_from_blue() -> None:
    assert [colour_of_a(i) for i in range(4)] == ["blue", "yellow", "blue", "yellow"]


def test_seeds_come_in_pairs() -> None:
    assert [seed_of(i, 10) for i in range(5)] == [10, 10, 11, 11, 12]  # the fifth unpaired


@pytest.mark.parametrize("seed0", [0, 5, 1000])
def test_matches_2j_and_2j_plus_1_share_a_seed_with_colours_swapped(seed0) -> None:
    for j in range(50):
        even, odd = 2 * j, 2 * j + 1
        assert seed_of(even, seed0) == seed_of(odd, seed0) == seed0 + j
        assert {colour_of_a(even), colour_of_a(odd)} == {"blue", "yellow"}
        assert colour_of_a(even) == "blue"
    assert len({seed_of(i, seed0) for i in range(200)}) == 100  # 200 matches: 100 starts


@pytest.mark.parametrize("index", [-1, 1.0, True])
def test_seed_of_refuses_a_bad_index(index) -> None:
    with pytest.raises(ValueError, match="index"):
        seed_of(index, 0)


HAND_MADE = [record(0, "blue", 2, 0),    # win
             record(1, "yellow", 1, 1),  # draw
             record(2, "blue", 0, 1),    # loss
             record(3, "yellow", 3, 1),  # win
             record(4, "blue", 1, 0),    # win
             record(5, "yellow", 0, 0)]  # draw


def test_summary_counts_hand_made_matches() -> None:
    summary = summarise(HAND_MADE, resamples=2000)
    overall = summary.overall
    assert (overall.matches, overall.wins, overall.draws, overall.losses) == (6, 3, 2, 1)
    assert (overall.goals_for, overall.goals_against) == (7, 3)
    assert overall.goals_for_per_match == pytest.approx(7 / 6)
    assert overall.goals_against_per_match == pytest.approx(3 / 6)
    assert overall.win_rate == pytest.approx(3 / 6)
    assert overall.score_rate == pytest.approx(4 / 6)
    assert overall.goal_difference_mean == pytest.approx(4 / 6)
    assert summary.win_interval == wilson_interval(3, 6)
    assert summary.score_interval == wilson_interval(4, 6)
    assert summary.goal_difference_interval == bootstrap_interval([2, 0, -1, 2, 1, 0], 0.95,
                                                                  2000, 0)


def test_summary_splits_by_as_colour() -> None:
    summary = summarise(HAND_MADE, resamples=2000)
    assert summary.as_blue == Tally(3, 2, 0, 1, 3, 1) == summary.by_colour("blue")
    assert summary.as_yellow == Tally(3, 1, 2, 0, 4, 2) == summary.by_colour("yellow")
    with pytest.raises(ValueError, match="colour"):
        summary.by_colour("green")


def test_a_tally_without_matches_has_no_rates() -> None:
    summary = summarise([record(0, "blue", 1, 0)])
    assert summary.as_yellow == Tally() and summary.as_yellow.win_rate is None
    assert summary.to_dict()["by_colour"]["yellow"]["score_rate"] is None


def test_a_tally_must_add_up() -> None:
    with pytest.raises(ValueError, match="wins \\+ draws \\+ losses"):
        Tally(matches=3, wins=1, draws=1, losses=0)


def test_summarise_refuses_no_matches() -> None:
    with pytest.raises(ValueError, match="at least one"):
        summarise([])


# --- the bar --------------------------------------------------------------------------------
def test_the_bar_is_met_by_a_clear_winner_over_200_matches() -> None:
    summary = summarise(records_with(120, 20, 60), resamples=1000)
    assert summary.overall.score_rate == pytest.approx(0.65)
    assert summary.beats_opponent and summary.bar_lower_bound > 0.5


def test_the_bar_needs_200_matches() -> None:
    summary = summarise(records_with(150, 0, 49), resamples=1000)  # 199 matches, 75 %
    assert summary.bar_lower_bound > 0.5 and not summary.beats_opponent
    assert BAR_MIN_MATCHES == 200


def test_the_bar_needs_the_lower_bound_above_a_half() -> None:
    summary = summarise(records_with(105, 0, 95), resamples=1000)  # 52.5 % of 200
    assert summary.bar_lower_bound < 0.5 and not summary.beats_opponent


def test_the_bar_is_at_95_percent_whatever_the_reported_confidence() -> None:
    summary = summarise(records_with(110, 0, 90), confidence=0.5, resamples=1000)  # 55 %
    assert summary.score_interval[0] > 0.5  # at 50 % confidence it would pass
    assert summary.bar_lower_bound == wilson_interval(110, 200, 0.95)[0] < 0.5
    assert not summary.beats_opponent


def test_draws_count_half_toward_the_bar() -> None:
    summary = summarise(records_with(100, 60, 40), resamples=1000)  # (100 + 30) / 200
    assert summary.overall.score_rate == pytest.approx(0.65)
    assert summary.bar_lower_bound == wilson_interval(130, 200)[0]
    assert summary.beats_opponent


# --- JSON and markdown ----------------------------------------------------------------------
def test_summary_json_round_trip() -> None:
    summary = summarise(HAND_MADE, confidence=0.9, resamples=1500, seed=4)
    data = json.loads(json.dumps(summary.to_dict()))
    assert EvaluationSummary.from_dict(data) == summary
    assert data["wins"] == 3 and data["score_interval"] == list(summary.score_interval)
    assert data["by_colour"]["yellow"]["draws"] == 2
    assert data["bar"] == {"min_matches": 200, "confidence": 0.95,
                           "score_rate_lower_bound": summary.bar_lower_bound,
                           "beats_opponent": False}


def test_record_json_round_trip() -> None:
    for played in HAND_MADE:
        data = json.loads(json.dumps(played.to_dict()))
        assert MatchRecord.from_dict(data) == played
        assert data["goals_for"] == played.goals_for and data["result"] == played.result


def test_markdown_table_carries_the_numbers() -> None:
    summary = summarise(HAND_MADE, resamples=2000)
    text = markdown_table(summary, "ppo_mlp", "baseline")
    assert "**ppo_mlp** vs **baseline**" in text
    assert "| either | 6 | 3 | 2 | 1 | 7 | 3 | 50.0 % | 66.7 % |" in text
    assert "| blue | 3 | 2 | 0 | 1 | 3 | 1 | 66.7 % | 66.7 % |" in text
    assert "| yellow | 3 | 1 | 2 | 0 | 4 | 2 | 33.3 % | 66.7 % |" in text
    low, high = summary.score_interval
    assert f"{100 * low:.1f} % – {100 * high:.1f} %" in text
    low, high = summary.goal_difference_interval
    assert f"| +0.67 | {low:+.2f} – {high:+.2f}" in text
    assert "1.17 / 0.50" in text and "**not met**" in text


def test_markdown_table_says_when_the_bar_is_met() -> None:
    text = markdown_table(summarise(records_with(120, 20, 60), resamples=1000), "a", "b")
    assert "**met**" in text and "200 matches" in text
