"""Ray RLlib: the envs RLlib sees, a checkpoint played as a team, and a tiny training run.

The fast tests start no Ray instance (an untrained RLModule is saved in an
algorithm checkpoint's layout by hand); the slow one trains on a local Ray
instance. The module is skipped where Ray RLlib (the ``scale`` extra) is not
installed.
"""

import json

import numpy as np
import pytest

pytest.importorskip("ray.rllib", reason="Ray RLlib is the scale extra")

from pettingzoo.test import parallel_api_test  # noqa: E402
from ray.rllib.algorithms.ppo import PPOConfig  # noqa: E402
from ray.rllib.core.columns import Columns  # noqa: E402
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig  # noqa: E402

from agents.evaluation_matches import match_team  # noqa: E402
from agents.registry import make_team  # noqa: E402
from agents.rllib_envs import (  # noqa: E402
    LEARNER_AGENTS,
    LearningTeamEnv,
    SelfPlayEnv,
    make_parallel_env,
    make_rllib_env,
)
from agents.rllib_team import (  # noqa: E402
    MODULE_ID,
    RL_MODULE_DIR,
    RLLIB_CHECKPOINT_FILE,
    RllibTeam,
    read_policy_info,
    write_policy_info,
)
from agents.rllib_training import ClusterTooSmall, RllibTrainConfig, check_cpus  # noqa: E402
from agents.team import StillTeam, TeamSpec, play_match  # noqa: E402
from agents.training_env import ObservationScaler, TeamEnv  # noqa: E402
from teamserver.observation import OBS_SIZE  # noqa: E402
from ubot_env.referee import MatchRules  # noqa: E402
from ubot_env.soccer import AGENTS, UbotSoccer2v2  # noqa: E402

SHORT = MatchRules(duration_s=1.0)


# --- the envs RLlib sees --------------------------------------------------------------------
def test_learning_team_env_passes_the_parallel_api_test() -> None:
    parallel_api_test(LearningTeamEnv("baseline", rules=SHORT), num_cycles=20)
    parallel_api_test(SelfPlayEnv(rules=SHORT), num_cycles=20)


def test_learning_team_env_is_team_env_split_into_its_two_robots() -> None:
    env, reference = LearningTeamEnv("baseline", rules=SHORT), TeamEnv("baseline", rules=SHORT)
    teams = set()
    for seed in range(6):
        obs, infos = env.reset(seed=seed)
        ref_obs, ref_info = reference.reset(seed=seed)
        assert env.agents == list(LEARNER_AGENTS)
        assert infos["learner_0"]["team"] == ref_info["team"] == env.team
        teams.add(env.team)
        for row, agent in enumerate(LEARNER_AGENTS):
            np.testing.assert_array_equal(obs[agent], ref_obs[row])
        actions = {a: np.full(6, 0.3 * (row + 1), np.float32)
                   for row, a in enumerate(LEARNER_AGENTS)}
        obs, rewards, terminated, truncated, infos = env.step(actions)
        ref_obs, _, ref_term, ref_trunc, ref_info = reference.step(
            np.stack([actions[a] for a in LEARNER_AGENTS]))
        for row, agent in enumerate(LEARNER_AGENTS):
            np.testing.assert_array_equal(obs[agent], ref_obs[row])
            assert rewards[agent] == pytest.approx(ref_info["agent_rewards"][row])
            assert terminated[agent] == ref_term and truncated[agent] == ref_trunc
            assert infos[agent]["score"] == ref_info["score"]
    assert teams == {"blue", "yellow"}  # the learner's colour is drawn per episode


def test_the_frozen_team_plays_inside_the_env() -> None:
    """The baseline moves its robots; a still opponent leaves them where the referee put them
    (RLlib never sees, nor acts for, the frozen team)."""
    moved = {}
    for opponent in ("baseline", "still"):
        env = LearningTeamEnv(opponent, team="blue", rules=MatchRules(duration_s=3.0))
        env.reset(seed=4)
        world = env.team_env.match.arena.world
        start = np.array([world.robot_pose(i)[:2] for i in (2, 3)])
        while env.agents:
            env.step({a: np.zeros(6, np.float32) for a in env.agents})
        end = np.array([world.robot_pose(i)[:2] for i in (2, 3)])
        moved[opponent] = float(np.linalg.norm(end - start, axis=1).max())
    assert moved["baseline"] > 0.2 and moved["still"] < 0.05


def test_selfplay_env_scales_every_robots_observation() -> None:
    env = SelfPlayEnv(rules=SHORT)
    obs, infos = env.reset(seed=2)
    raw = env.match._observations()
    scaler = ObservationScaler(env.match.field)
    assert env.agents == list(AGENTS)
    for agent in AGENTS:
        np.testing.assert_array_equal(obs[agent], scaler(raw[agent]))
        assert env.observation_space(agent).contains(obs[agent])
    assert infos["yellow_0"]["team"] == "yellow"


def test_rllib_sees_the_learners_through_its_own_pettingzoo_wrapper() -> None:
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    env = make_rllib_env({"mode": "baseline", "opponent": "still", "match_s": 1.0})
    assert isinstance(env, ParallelPettingZooEnv)
    assert set(env.observation_space) == set(LEARNER_AGENTS)
    assert env.observation_space["learner_0"].shape == (OBS_SIZE,)
    obs, _ = env.reset(seed=0)
    _, rewards, terminated, truncated, _ = env.step(
        {a: np.zeros(6, np.float32) for a in obs})
    assert set(rewards) == set(LEARNER_AGENTS) and "__all__" in terminated | truncated
    selfplay = make_rllib_env({"mode": "selfplay", "match_s": 1.0})
    assert set(selfplay.observation_space) == set(AGENTS)
    with pytest.raises(ValueError, match="mode"):
        make_parallel_env({"mode": "league"})
    with pytest.raises(ValueError, match="unknown env_config"):
        make_parallel_env({"duration": 3})


# --- the training config, built without Ray ---------------------------------------------------
def test_train_config_maps_every_robot_to_the_one_policy_and_validates() -> None:
    config = RllibTrainConfig(num_env_runners=3, envs_per_runner=2, cpus_per_runner=2)
    algo = config.algorithm_config()
    assert algo.num_env_runners == 3 and algo.num_envs_per_env_runner == 2
    assert algo.num_cpus_per_env_runner == 2
    assert set(algo.policies) == {MODULE_ID} and list(algo.policies_to_train) == [MODULE_ID]
    assert {algo.policy_mapping_fn(a, None) for a in (*LEARNER_AGENTS, *AGENTS)} == {MODULE_ID}
    assert config.env_config()["opponent"] == "baseline"
    assert RllibTrainConfig(mode="selfplay").robots_learning == 4
    for bad in ({"mode": "league"}, {"num_env_runners": -1}, {"minibatch": 4096},
                {"reward": {"speed": 1.0}}, {"total_steps": 0},
                {"iterations": None, "total_steps": None}):
        with pytest.raises(ValueError):
            RllibTrainConfig(**bad)
    with pytest.raises(ValueError, match="unknown RLlib training settings"):
        RllibTrainConfig.from_dict({"n_envs": 4})


def test_runners_that_do_not_fit_the_cluster_fail_instead_of_waiting() -> None:
    config = RllibTrainConfig(num_env_runners=3, cpus_per_runner=2)
    assert check_cpus(config, {"CPU": 6.0}) == 6.0
    with pytest.raises(ClusterTooSmall, match="need 6 CPUs; the Ray cluster has 4"):
        check_cpus(config, {"CPU": 4.0})


# --- a checkpoint played as a team ------------------------------------------------------------
@pytest.fixture(scope="module")
def untrained_checkpoint(tmp_path_factory):
    """An untrained PPO RLModule in an RLlib algorithm checkpoint's layout, no Ray started."""
    path = tmp_path_factory.mktemp("rllib") / "untrained"
    env = LearningTeamEnv("still", rules=SHORT)
    spec = PPOConfig().get_default_rl_module_spec()
    spec.observation_space = env.observation_space(LEARNER_AGENTS[0])
    spec.action_space = env.action_space(LEARNER_AGENTS[0])
    spec.model_config = DefaultModelConfig(fcnet_hiddens=[32], vf_share_layers=False)
    spec.build().save_to_path(path / RL_MODULE_DIR / MODULE_ID)
    (path / RLLIB_CHECKPOINT_FILE).write_text("{}")
    write_policy_info(path, note="untrained")
    return path


def test_make_team_plays_an_rllib_checkpoint_folder(untrained_checkpoint) -> None:
    team = make_team(str(untrained_checkpoint))
    assert isinstance(team, RllibTeam) and read_policy_info(untrained_checkpoint)["note"]
    env = UbotSoccer2v2(rules=SHORT)
    result = play_match(env, team, StillTeam(), seed=5)
    assert result.match_time_s == pytest.approx(1.0)
    assert isinstance(match_team(str(untrained_checkpoint), "A"), RllibTeam)


def test_rllib_team_acts_as_the_module_on_scaled_observations(untrained_checkpoint) -> None:
    """What the team plays is the module's mean on the observations RLlib trained on."""
    team = RllibTeam(untrained_checkpoint)
    env = LearningTeamEnv("still", team="yellow", rules=SHORT)
    scaled, _ = env.reset(seed=1)
    raw = env.team_env.match._observations()
    team.reset(TeamSpec.of(env.team_env.match, "yellow"))
    actions = team.act({a: raw[a] for a in ("yellow_0", "yellow_1")})
    import torch

    batch = torch.from_numpy(np.stack([scaled[a] for a in LEARNER_AGENTS]))
    with torch.no_grad():
        inputs = team.module.forward_inference({Columns.OBS: batch})[Columns.ACTION_DIST_INPUTS]
    mean = np.clip(inputs[:, :6].numpy(), -1.0, 1.0)  # a diagonal Gaussian: mean, then log std
    np.testing.assert_allclose(actions["yellow_0"], mean[0], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(actions["yellow_1"], mean[1], rtol=1e-6, atol=1e-7)
    assert team.act({}) == {}
    np.testing.assert_array_equal(team.act({a: raw[a] for a in ("yellow_0", "yellow_1")})
                                  ["yellow_0"], actions["yellow_0"])  # deterministic


def test_rllib_team_checks_the_match_it_plays(untrained_checkpoint, tmp_path) -> None:
    team = RllibTeam(untrained_checkpoint)
    with pytest.raises(RuntimeError, match="before reset"):
        team.act({"blue_0": np.zeros(OBS_SIZE)})
    env = UbotSoccer2v2(rules=SHORT, decision_ticks=10)
    with pytest.raises(ValueError, match="decide every"):
        team.reset(TeamSpec.of(env, "blue"))
    with pytest.raises(FileNotFoundError):  # a folder without a checkpoint is not a team
        make_team(str(tmp_path))
    with pytest.raises(FileNotFoundError, match="no RLlib checkpoint"):
        RllibTeam(tmp_path)


def test_match_runner_reloads_a_checkpoint_saved_again(untrained_checkpoint) -> None:
    from agents.evaluation_matches import _stamp

    before = _stamp(str(untrained_checkpoint))
    info = json.loads((untrained_checkpoint / "ubot_policy.json").read_text())
    write_policy_info(untrained_checkpoint, **{**info, "note": "saved again, longer"})
    assert _stamp(str(untrained_checkpoint)) != before


# --- a tiny training run on a local Ray instance -------------------------------------------------
@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_tiny_rllib_run_saves_a_checkpoint_that_plays(tmp_path) -> None:
    from ubot_cli.train_rllib import main

    out = tmp_path / "run"
    summary = main(["--iterations", "2", "--num-env-runners", "1", "--num-cpus", "2",
                    "--match-s", "5", "--train-batch", "200", "--minibatch", "100",
                    "--epochs", "1", "--checkpoint-every", "1", "--eval-matches", "2",
                    "--eval-duration", "5", "--eval-workers", "1", "--no-progress",
                    "--out", str(out)])
    assert summary["iterations"] == 2 and summary["env_steps"] >= 400
    assert summary["robot_steps"] == 2 * summary["env_steps"]
    lines = (out / "progress.jsonl").read_text().splitlines()
    assert [json.loads(line)["iteration"] for line in lines] == [1, 2]
    assert (out / "checkpoints" / "iter_00002" / RLLIB_CHECKPOINT_FILE).is_file()
    assert summary["evaluation"]["matches"] == 2
    assert (out / "eval" / "eval.md").read_text().count("| either |") == 1

    team = make_team(summary["final"])
    assert isinstance(team, RllibTeam) and team.info["trained_with"]["mode"] == "baseline"
    env = UbotSoccer2v2(rules=MatchRules(duration_s=5.0))
    result = play_match(env, team, make_team("baseline"), seed=3)
    assert result.match_time_s == pytest.approx(5.0)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_selfplay_trains_all_four_robots_as_one_policy(tmp_path) -> None:
    from agents.rllib_training import train

    config = RllibTrainConfig(mode="selfplay", iterations=1, num_env_runners=0, match_s=5.0,
                              train_batch=100, minibatch=100, num_epochs=1, checkpoint_every=0)
    summary = train(config, tmp_path / "selfplay", num_cpus=1)
    assert summary["robot_steps"] == 4 * summary["env_steps"] >= 400
    team = make_team(summary["final"])
    result = play_match(UbotSoccer2v2(rules=SHORT), team, make_team(summary["final"]), seed=0)
    assert result.match_time_s == pytest.approx(1.0)
