"""The trained policies shipped in the repo load, play, and are what their docs say they are:
``trained``, the pure learned team, and ``residual``, the PPO correction on the baseline."""

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="needs the train extra (stable_baselines3)")
pytest.importorskip("torch", reason="needs the train extra (torch)")

from agents.evaluation_matches import EvaluationConfig, evaluate  # noqa: E402
from agents.learned import (  # noqa: E402
    RESIDUAL_POLICY,
    SHIPPED_POLICIES,
    SHIPPED_POLICY,
    LearnedTeam,
    read_policy_info,
)
from agents.registry import make_team  # noqa: E402
from agents.team import TeamSpec, play_match  # noqa: E402
from ubot_env.referee import MatchRules  # noqa: E402
from ubot_env.soccer import UbotSoccer2v2  # noqa: E402

POLICIES = Path(__file__).resolve().parents[2] / "agents" / "policies"
SHIPPED = POLICIES / "pure_ppo.zip"
RESIDUAL = POLICIES / "residual_ppo.zip"


def test_the_shipped_pure_policy_records_how_it_was_made() -> None:
    """Only a network at play time: no prior, robot-centred features, relative targets."""
    assert SHIPPED == SHIPPED_POLICY == SHIPPED_POLICIES["trained"]
    info = read_policy_info(SHIPPED)
    assert info["algorithm"] == "PPO" and info["prior"] is None
    assert info["relative_targets"] is True and info["relative_reach"] == 1.5
    made = info["trained_with"]
    assert made["features"] == "ego" and made["opponent"] == "baseline"
    assert made["seed"] == 3  # the best of issue 22's three seeds over 200 fresh matches


def _as_run(recipe: dict, made: dict) -> dict:
    """The recipe as a run recorded it before ``linear_backend`` existed: that setting picks
    whose matrix products the learner runs on (those runs had torch's own; the recipe now
    says "auto"), not what they compute, so it is left out of the comparison."""
    if "linear_backend" in made:
        return recipe
    return {k: v for k, v in recipe.items() if k != "linear_backend"}


@pytest.mark.parametrize("name, seed", [("pure_ppo.zip", 3), ("pure_ppo_seed2.zip", 2)])
def test_the_one_command_seeds_policies_were_made_by_the_shipped_recipe(name, seed) -> None:
    """The shipped ``trained`` (seed 3) and seed 2's, kept beside it: issue 22's recipe."""
    from agents.training import TrainConfig

    made = read_policy_info(POLICIES / name)["trained_with"]
    recipe = _as_run(TrainConfig.from_file(POLICIES.parent / "configs" / "pure_ppo.toml")
                     .to_dict(), made)
    assert made == {**{k: recipe[k] for k in made}, "seed": seed}  # only the seed differs
    # settings added after seed 2 was trained, at the defaults it ran with
    missing = {k: recipe[k] for k in set(recipe) - set(made)}
    assert missing.items() <= {"rollout_workers": False, "match_processes": 0}.items()


def test_seed_1s_policy_was_made_in_two_runs() -> None:
    """agents/policies/pure_ppo_seed1.zip, the first ``trained``: pure_ppo_more from the wip."""
    info = read_policy_info(POLICIES / "pure_ppo_seed1.zip")
    assert info["prior"] is None and info["relative_targets"] is True
    made = info["trained_with"]
    assert made["features"] == "ego" and made["seed"] == 1
    assert made["start_from"] == "agents/policies/pure_ppo_wip.zip"  # its first stage


def test_the_shipped_residual_records_how_it_was_made() -> None:
    assert RESIDUAL == RESIDUAL_POLICY == SHIPPED_POLICIES["residual"]
    info = read_policy_info(RESIDUAL)
    assert info["algorithm"] == "PPO" and info["prior"] == "baseline"
    assert info["steps"] >= 1_000_000 and info["wall_s"] > 0
    assert info["trained_with"]["opponent"] == "baseline"


@pytest.mark.parametrize("seed", [2, 3])
def test_the_residual_recipes_other_seeds_were_made_by_the_shipped_recipe(seed) -> None:
    """agents/policies/residual_ppo_seed{2,3}.zip: each run's final.zip, like seed 1's."""
    from agents.training import TrainConfig

    info = read_policy_info(POLICIES / f"residual_ppo_seed{seed}.zip")
    recipe = TrainConfig.from_file(POLICIES.parent / "configs" / "residual_ppo.toml").to_dict()
    made = info["trained_with"]
    assert made == {**_as_run(recipe, made), "seed": seed}  # only the seed differs
    assert info["prior"] == "baseline" and info["steps"] == read_policy_info(RESIDUAL)["steps"]


@pytest.mark.parametrize("name", ["trained", "residual"])
def test_shipped_policy_plays_a_short_match_as_either_colour(name) -> None:
    for colour in ("blue", "yellow"):
        env = UbotSoccer2v2(rules=MatchRules(duration_s=5.0))
        team = make_team(name)
        assert isinstance(team, LearnedTeam)
        teams = (team, make_team("baseline"))
        blue, yellow = teams if colour == "blue" else teams[::-1]
        result = play_match(env, blue, yellow, seed=3)
        assert result.match_time_s == 5.0


def test_shipped_residual_departs_from_the_baseline() -> None:
    """It has learned something: its commands are not the baseline's (a fresh match)."""
    env = UbotSoccer2v2(rules=MatchRules(duration_s=5.0))
    obs, _ = env.reset(seed=0)
    learned, scripted = make_team(str(RESIDUAL)), make_team("baseline")
    learned.reset(TeamSpec.of(env, "blue"), 0)
    scripted.reset(TeamSpec.of(env, "blue"), 0)
    mine = {a: o for a, o in obs.items() if a.startswith("blue")}
    ours, theirs = learned.act(mine), scripted.act(mine)
    assert any(not np.array_equal(ours[a], theirs[a]) for a in mine)


@pytest.mark.slow
@pytest.mark.parametrize("policy", [SHIPPED, RESIDUAL], ids=["pure", "residual"])
def test_shipped_policy_beats_the_baseline_over_200_matches(policy) -> None:
    """The README's bar, replayed on the same 200 paired-seed matches. Their exact table can
    differ between machines and installs (a match turns on its floats' last bits), so the
    bar is what is checked, not the counts."""
    run = evaluate(EvaluationConfig(policy=str(policy), opponent="baseline", matches=200),
                   workers=2)
    assert run.summary.beats_opponent, run.summary.to_dict()
