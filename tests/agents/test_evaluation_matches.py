"""agents.evaluation_matches: the config, the env settings a policy file asks for, paired seeds on
played matches, one load of a policy file per worker, and evaluate() called twice in one
process on one worker and on two."""

from __future__ import annotations

import os

import pytest

from agents import evaluation_matches as match_runner
from agents.evaluation import MatchRecord, summarise
from agents.evaluation_matches import (
    EvaluationConfig,
    EvaluationRun,
    GifRequest,
    evaluate,
    match_env_settings,
    match_team,
    play_evaluation_match,
    policy_label,
)
from agents.registry import make_team
from agents.team import StillTeam


# --- the config -----------------------------------------------------------------------------
@pytest.mark.parametrize(("kwargs", "named"), [
    ({"matches": 0}, "matches"), ({"matches": 2.0}, "matches"), ({"matches": True}, "matches"),
    ({"seed": -1}, "seed"), ({"seed": 1.5}, "seed"), ({"vision": "x-ray"}, "vision"),
    ({"duration_s": -3.0}, "duration_s"),
])
def test_an_impossible_config_is_refused_naming_the_field(kwargs, named) -> None:
    with pytest.raises(ValueError, match=named):
        EvaluationConfig("baseline", "still", **kwargs)


def test_a_config_knows_whether_its_matches_are_all_paired() -> None:
    assert EvaluationConfig("a", "b", matches=4).paired
    assert not EvaluationConfig("a", "b", matches=5).paired


@pytest.mark.parametrize("name", ["fps", "speed", "pixels_per_metre"])
def test_a_gif_request_needs_positive_numbers(name, tmp_path) -> None:
    with pytest.raises(ValueError, match=name):
        GifRequest(tmp_path / "a.gif", **{name: 0.0})


def test_policy_labels_are_short() -> None:
    assert policy_label("baseline") == "baseline"
    assert policy_label("out/ppo/ppo_mlp.zip") == "ppo_mlp"


# --- env settings from a policy file's info -------------------------------------------------
class _Learned:
    """Stands in for a learned team: only its file's ``info`` matters here."""

    def __init__(self, **info) -> None:
        self.info = info


def test_env_settings_follow_a_learned_policys_file() -> None:
    assert match_env_settings(make_team("baseline"), make_team("still")) == {}
    learned = _Learned(relative_targets=True, relative_reach=0.5, decision_s=0.06, epochs=3)
    assert match_env_settings(learned) == {
        "relative_targets": True, "relative_reach": 0.5, "decision_ticks": 3}
    assert match_env_settings(learned, _Learned(relative_targets=True, relative_reach=0.5)) == {
        "relative_targets": True, "relative_reach": 0.5, "decision_ticks": 3}
    # teams that read their actions differently get them read per team; a scripted team
    # reads absolute targets, so a relative policy's reach never clips the baseline
    assert match_env_settings(learned, make_team("baseline")) == {
        "relative_targets": {"blue": True, "yellow": False},
        "relative_reach": {"blue": 0.5, "yellow": 1.0}, "decision_ticks": 3}
    assert match_env_settings(_Learned(relative_targets=False), learned)["relative_targets"] \
        == {"blue": False, "yellow": True}


@pytest.mark.parametrize(("a", "b", "named"), [
    (_Learned(decision_s=0.1), _Learned(decision_s=0.2), "decision_ticks"),
    (_Learned(decision_s=0.05), _Learned(), "whole number"),
])
def test_teams_that_cannot_share_a_match_are_refused(a, b, named) -> None:
    with pytest.raises(ValueError, match=named):
        match_env_settings(a, b)


# --- one load of a policy file per worker ---------------------------------------------------
class _FileTeam(StillTeam):
    """Stands in for a LearnedTeam: plays still, says it needs nothing of the env."""

    info: dict = {}


@pytest.fixture
def counted_loads(monkeypatch, tmp_path):
    """``make_team`` counting its calls, a policy file being any spec ending in .zip; the
    per-process cache emptied before and after."""
    calls: list[str] = []

    def fake_make_team(spec: str):
        calls.append(spec)
        return _FileTeam() if spec.endswith(".zip") else make_team(spec)

    match_runner._loaded_policy.cache_clear()
    monkeypatch.setattr(match_runner, "make_team", fake_make_team)
    path = tmp_path / "policy.zip"
    path.write_bytes(b"weights")
    yield str(path), calls
    match_runner._loaded_policy.cache_clear()


def test_a_policy_file_is_loaded_once_per_process(counted_loads) -> None:
    path, calls = counted_loads
    first = match_team(path, "A")
    assert match_team(path, "A") is first
    assert calls == [path]


def test_scripted_teams_are_made_fresh_for_every_match(counted_loads) -> None:
    _, calls = counted_loads
    assert match_team("baseline", "B") is not match_team("baseline", "B")
    assert calls == ["baseline", "baseline"]


def test_the_same_file_on_both_sides_gives_two_teams(counted_loads) -> None:
    path, calls = counted_loads
    assert match_team(path, "A") is not match_team(path, "B")
    assert match_team(path, "B") is match_team(path, "B")
    assert len(calls) == 2


def test_a_policy_file_rewritten_in_place_is_loaded_again(counted_loads) -> None:
    path, calls = counted_loads
    first = match_team(path, "A")
    with open(path, "wb") as file:  # a training checkpoint saved over the last one
        file.write(b"newer weights")
    os.utime(path, ns=(os.stat(path).st_atime_ns, os.stat(path).st_mtime_ns + 1))
    assert match_team(path, "A") is not first
    assert len(calls) == 2


def test_matches_of_one_worker_share_the_loaded_policy(counted_loads) -> None:
    path, calls = counted_loads
    config = EvaluationConfig(path, "still", matches=4, seed=3, duration_s=0.5)
    records = [play_evaluation_match(config, i)[0] for i in range(4)]
    assert calls == [path, "still"] + ["still"] * 3  # the file once, the scripted team each time
    assert [(r.seed, r.colour) for r in records] == [(3, "blue"), (3, "yellow"),
                                                    (4, "blue"), (4, "yellow")]


def test_a_missing_policy_file_is_left_to_make_team() -> None:
    with pytest.raises(FileNotFoundError, match="no-such.zip"):
        match_team("no-such.zip", "A")


# --- evaluate -------------------------------------------------------------------------------
def test_evaluate_twice_in_one_process_on_one_worker_and_on_two() -> None:
    config = EvaluationConfig("baseline", "random", matches=3, seed=7, duration_s=1.0)
    seen: list[MatchRecord] = []
    one = evaluate(config, workers=1, on_record=seen.append, bootstrap_resamples=500)
    two = evaluate(config, workers=2, bootstrap_resamples=500)
    assert isinstance(one, EvaluationRun) and one.gif_frames == 0 and one.env_settings == {}
    assert [(r.index, r.seed, r.colour) for r in one.records] == [
        (0, 7, "blue"), (1, 7, "yellow"), (2, 8, "blue")]  # the odd last match unpaired
    assert sorted(seen, key=lambda r: r.index) == one.records
    assert two.records == one.records and two.summary == one.summary
    assert one.summary == summarise(one.records, 0.95, 500, seed=7)
    assert one.wall_s > 0.0


@pytest.mark.parametrize(("kwargs", "named"), [
    ({"workers": 0}, "workers"), ({"workers": True}, "workers"),
    ({"confidence": 1.0}, "confidence"), ({"bootstrap_resamples": 0}, "bootstrap_resamples"),
])
def test_evaluate_refuses_impossible_options(kwargs, named) -> None:
    with pytest.raises(ValueError, match=named):
        evaluate(EvaluationConfig("baseline", "still", matches=1), **kwargs)


def test_evaluate_refuses_an_unknown_team_before_any_match() -> None:
    with pytest.raises(ValueError, match="no-such-team"):
        evaluate(EvaluationConfig("still", "no-such-team", matches=1))
