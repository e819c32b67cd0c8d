"""The SB3 adapter: TeamEnv (gymnasium), SharedPolicyVecEnv (one robot per slot), residuals."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="needs the train extra (stable_baselines3)")
from gymnasium.utils.env_checker import check_env  # noqa: E402
from stable_baselines3.common.env_checker import check_env as sb3_check_env  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from agents.learned import LearnedTeam, save_policy  # noqa: E402
from agents.registry import make_team  # noqa: E402
from agents.team import StillTeam, play_match  # noqa: E402
from agents.training import TrainConfig, build_model  # noqa: E402
from agents.training_env import (  # noqa: E402
    ObservationScaler,
    ResidualPrior,
    SharedPolicyVecEnv,
    TeamEnv,
    make_team_vec_env,
)
from teamserver.observation import OBS_SIZE  # noqa: E402
from ubot_env.referee import MatchRules  # noqa: E402
from ubot_env.rewards import REWARD_TERMS  # noqa: E402
from ubot_env.soccer import UbotSoccer2v2  # noqa: E402

SHORT = MatchRules(duration_s=1.0)


@pytest.mark.parametrize("prior", [None, "baseline"])
def test_team_env_passes_gymnasium_and_sb3_checks(prior) -> None:
    env = TeamEnv("still", prior=prior, rules=SHORT)
    check_env(env, skip_render_check=True)
    sb3_check_env(TeamEnv("still", prior=prior, rules=SHORT), warn=False)
    features = OBS_SIZE + (6 if prior else 0)
    assert env.observation_space.shape == (2, features)
    assert env.action_space.shape == (2, 6)


def test_team_env_plays_the_drawn_colour_and_reports_both_robots() -> None:
    env = TeamEnv(StillTeam(), rules=SHORT)
    teams = set()
    for seed in range(6):
        obs, info = env.reset(seed=seed)
        teams.add(info["team"])
        assert obs.shape == (2, OBS_SIZE) and np.all(np.isfinite(obs))
        obs, reward, terminated, truncated, info = env.step(np.zeros((2, 6)))
        assert info["reward_terms"].shape == (2, len(REWARD_TERMS))
        assert reward == pytest.approx(info["agent_rewards"].mean())
    assert teams == {"blue", "yellow"}
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(6))


def test_team_env_observations_are_the_match_observations_scaled() -> None:
    env = TeamEnv("still", team="yellow", rules=SHORT)
    obs, _ = env.reset(seed=3)
    raw = env.match._observations()
    scaler = ObservationScaler(env.match.field)
    np.testing.assert_array_equal(obs, np.stack([scaler(raw["yellow_0"]), scaler(raw["yellow_1"])]))
    assert np.abs(obs).max() <= 1.0 + 1e-6  # still robots and a ball at rest stay in range


def test_a_new_opponent_takes_over_at_the_next_reset() -> None:
    env = TeamEnv("still", rules=SHORT)
    env.reset(seed=0)
    env.set_opponent("random")
    assert isinstance(env.opponent, StillTeam)
    env.reset(seed=1)
    assert type(env.opponent).__name__ == "RandomTeam"
    with pytest.raises(TypeError, match="opponent"):
        env.set_opponent(42)


def test_the_learner_reads_its_targets_its_way_and_the_opponent_its_own() -> None:
    # A relative learner against the baseline: the baseline's targets stay absolute (its
    # reach never clips them), whichever colour the learner draws; in self-play both teams
    # read as the learner does.
    env = TeamEnv("baseline", rules=SHORT, relative_targets=True, relative_reach=1.5)
    for seed in range(4):
        _, info = env.reset(seed=seed)
        mine, theirs = env.match.codec_of(env.team), env.match.codec_of(env.opponent_team)
        assert mine.relative and mine.reach == 1.5 and not theirs.relative
        assert env.opponent.spec.codec == theirs
    both = TeamEnv("self", rules=SHORT, relative_targets=True, relative_reach=1.5)
    both.reset(seed=0)
    assert both.match.codec.relative and both.match.codec.reach == 1.5


def test_shared_vec_env_splits_teams_into_robots_and_episode_ends() -> None:
    venv = SharedPolicyVecEnv(DummyVecEnv([lambda: TeamEnv("still", rules=SHORT)] * 2))
    assert venv.num_envs == 4 and venv.observation_space.shape == (OBS_SIZE,)
    venv.seed(5)
    obs = venv.reset()
    assert obs.shape == (4, OBS_SIZE) and len(venv.reset_infos) == 4
    for _ in range(10):  # 1 s of match = 10 decisions
        obs, rewards, dones, infos = venv.step(np.zeros((4, 6)))
        assert [i["robot"] for i in infos] == [0, 1, 0, 1]
        assert dones[0] == dones[1] and dones[2] == dones[3]
    assert dones.all(), "a 1 s match ends after 10 decisions"
    for r, info in enumerate(infos):
        assert info["terminal_observation"].shape == (OBS_SIZE,)
        assert info["TimeLimit.truncated"] is True
        assert info["reward_terms"].shape == (len(REWARD_TERMS),)
        # the terminal observation is that robot's own row, the new obs the next episode's
        assert not np.array_equal(info["terminal_observation"], obs[r])
    venv.close()


def test_shared_vec_env_rewards_are_per_robot() -> None:
    venv = SharedPolicyVecEnv(DummyVecEnv([lambda: TeamEnv("still", rules=SHORT)]))
    venv.seed(2)
    venv.reset()
    rng = np.random.default_rng(0)
    seen_different = False
    for _ in range(9):
        _, rewards, _, infos = venv.step(rng.uniform(-1, 1, (2, 6)))
        weights = np.array([10.0, 1.0, 0.2, 0.2, 0.01])
        for r in range(2):
            assert rewards[r] == pytest.approx(float(infos[r]["reward_terms"] @ weights), abs=1e-5)
        seen_different |= rewards[0] != rewards[1]
    assert seen_different, "robot_to_ball and energy differ between the robots"


def test_subprocess_vec_env_matches_in_process_vec_env() -> None:
    def run(subprocess: bool) -> np.ndarray:
        venv = make_team_vec_env(2, "baseline", seed=11, subprocess=subprocess, rules=SHORT)
        out = [venv.reset()]
        rng = np.random.default_rng(1)
        for _ in range(6):
            out.append(venv.step(rng.uniform(-1, 1, (4, 6)))[0])
        venv.close()
        return np.array(out)

    np.testing.assert_array_equal(run(True), run(False))


def test_residual_prior_validates_and_clips() -> None:
    with pytest.raises(ValueError, match="prior"):
        ResidualPrior("nobody")
    with pytest.raises(ValueError, match="residual_scale"):
        ResidualPrior("baseline", (0.1, 0.1))
    prior = ResidualPrior("baseline", (0.5,) * 6)
    prior._last = np.array([[0.9] * 6, [-0.9] * 6])
    np.testing.assert_allclose(prior.apply(np.ones((2, 6)) * 5), [[1.0] * 6, [-0.4] * 6])


def test_a_zero_residual_plays_exactly_the_baseline(tmp_path) -> None:
    """The residual head starts at zero, so the untrained policy is the baseline itself."""
    config = TrainConfig(prior="baseline", n_envs=1, n_steps=64, batch_size=64)
    venv = make_team_vec_env(1, "still", subprocess=False, **config.env_kwargs())
    model = build_model(config, venv, None)
    path = save_policy(model, tmp_path / "zero.zip", **config.policy_info())
    venv.close()
    rules = MatchRules(duration_s=6.0)
    envs = [UbotSoccer2v2(rules=rules), UbotSoccer2v2(rules=rules)]
    learned = play_match(envs[0], LearnedTeam(path), make_team("baseline"), seed=4)
    scripted = play_match(envs[1], make_team("baseline"), make_team("baseline"), seed=4)
    assert learned.score == scripted.score
    np.testing.assert_array_equal(envs[0].state(), envs[1].state())
    assert np.abs(envs[0].state()[:2]).max() > 0  # something happened


def test_make_team_takes_policy_files(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="no policy file"):
        make_team(str(tmp_path / "missing.zip"))
    with pytest.raises(ValueError, match="policy file"):
        make_team("champion")


# --- self-play: the learner plays both teams ---------------------------------------------------
@pytest.mark.parametrize("prior", [None, "baseline"])
def test_self_play_has_four_rows_its_team_first_and_passes_the_checks(prior) -> None:
    env = TeamEnv("self", prior=prior, rules=SHORT)
    check_env(env, skip_render_check=True)
    features = OBS_SIZE + (6 if prior else 0)
    assert env.observation_space.shape == (4, features)
    assert env.action_space.shape == (4, 6)
    obs, info = env.reset(seed=3)
    team, other = env.team, env.opponent_team
    assert env.rows == (f"{team}_0", f"{team}_1", f"{other}_0", f"{other}_1")
    assert info["row_teams"] == [team, team, other, other]
    _, _, _, _, info = env.step(np.zeros((4, 6)))
    assert info["agent_rewards"].shape == (4,) and info["reward_terms"].shape == (4, 5)
    with pytest.raises(ValueError, match="plays itself"):
        env.set_opponent("baseline")
    with pytest.raises(ValueError, match=r"\(4, 6\)"):
        env.step(np.zeros((2, 6)))


def test_self_play_rows_are_each_robots_own_view_and_reward() -> None:
    env = TeamEnv("self", scale_observations=False, rules=SHORT)
    obs, _ = env.reset(seed=8)
    match_obs = env._observations
    for row, agent in enumerate(env.rows):
        np.testing.assert_array_equal(obs[row], match_obs[agent].astype(np.float32))
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs, reward, _, _, info = env.step(rng.uniform(-1, 1, (4, 6)))
    assert reward == pytest.approx(info["agent_rewards"][:2].mean())
    goal_terms = info["reward_terms"][:, 0]  # a goal is +1 for one team, -1 for the other
    assert goal_terms[0] == goal_terms[1] == -goal_terms[2] == -goal_terms[3]


def test_a_zero_residual_in_self_play_is_the_baseline_against_itself() -> None:
    def states(opponent: str) -> list[bytes]:
        env = TeamEnv(opponent, team="blue", prior="baseline", rules=MatchRules(duration_s=4.0))
        env.reset(seed=6)
        rows = env.action_space.shape[0]
        out, done = [], False
        while not done:
            _, _, terminated, truncated, _ = env.step(np.zeros((rows, 6)))
            out.append(env.match.state().tobytes())
            done = terminated or truncated
        return out

    assert states("self") == states("baseline")


def test_shared_vec_env_in_self_play_gives_four_robots_a_match_each_its_own_score() -> None:
    venv = SharedPolicyVecEnv(DummyVecEnv([lambda: TeamEnv("self", rules=SHORT)] * 2))
    assert venv.robots_per_env == 4 and venv.num_envs == 8
    venv.seed(1)
    assert venv.reset().shape == (8, OBS_SIZE)
    _, rewards, dones, infos = venv.step(np.zeros((8, 6)))
    assert [i["robot"] for i in infos] == [0, 1, 2, 3] * 2
    for k in range(2):
        mine, theirs = infos[4 * k], infos[4 * k + 2]
        assert mine["team"] != theirs["team"] and mine["score"] == theirs["score"][::-1]
    assert venv._env_indices([5]) == [1]
    venv.close()


def test_self_play_trains_with_ppo_and_refuses_a_league() -> None:
    with pytest.raises(ValueError, match="self"):
        TrainConfig(opponent="self", league_every=1000)
    config = TrainConfig(opponent="self", n_envs=1, n_steps=32, batch_size=128)
    assert config.robots_per_match == 4
    with pytest.raises(ValueError, match="batch_size"):
        TrainConfig(opponent="self", n_envs=1, n_steps=16, batch_size=128)
    venv = make_team_vec_env(1, "self", subprocess=False, **config.env_kwargs())
    model = build_model(config, venv, None)
    model.learn(128)
    assert model.num_timesteps == 128
    venv.close()


def test_shared_vec_env_delegates_every_vec_env_method_per_robot() -> None:
    """set_options, seed, get_attr, set_attr, env_method, env_is_wrapped reach the matches;
    what comes back is one entry per robot asked for."""
    from gymnasium.wrappers import TimeLimit

    venv = SharedPolicyVecEnv(DummyVecEnv([lambda: TeamEnv("still", rules=SHORT)] * 2))
    assert venv.num_envs == 4
    assert venv.get_attr("team_choice") == ["random"] * 4
    assert venv.get_attr("team_choice", indices=[3, 1]) == ["random", "random"]
    venv.set_attr("team_choice", "blue", indices=[2])  # robot 2 is match 1's first
    assert venv.get_attr("team_choice") == ["random", "random", "blue", "blue"]
    assert venv.env_method("get_wrapper_attr", "team_choice", indices=3) == ["blue"]
    assert venv.env_is_wrapped(TimeLimit) == [False] * 4
    with pytest.raises(IndexError, match="robot index 4"):
        venv.get_attr("team_choice", indices=[4])
    # Options and seeds reach the next reset: robots placed where the options say.
    poses = [(-1.0, 0.5, 0.0), (-1.0, -0.5, 0.0), (1.0, 0.5, np.pi), (1.0, -0.5, np.pi)]
    venv.seed(5)
    venv.set_options({"poses": poses})
    venv.reset()
    for match in venv.venv.envs:
        assert np.allclose(match.unwrapped.match.arena.world.robot_poses()[:, :2],
                           np.array(poses)[:, :2], atol=1e-9)
    venv.set_options([{"poses": poses}] * 2 + [None] * 2)  # per robot, match by match
    with pytest.raises(ValueError, match="match 0"):
        venv.set_options([{"poses": poses}, None, None, None])
    with pytest.raises(ValueError, match="3 options for 4 robots"):
        venv.set_options([None] * 3)
