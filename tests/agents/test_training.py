"""Training runs: the config, a smoke run that saves, resumes, loads and plays, warm starts."""

import json

import numpy as np
import pytest

pytest.importorskip("torch", reason="needs the train extra (torch)")
pytest.importorskip("stable_baselines3", reason="needs the train extra (stable_baselines3)")
import torch  # noqa: E402

from agents.imitation import Demonstrations, clone_into, collect_demonstrations  # noqa: E402
from agents.learned import load_model, read_policy_info  # noqa: E402
from agents.registry import make_team  # noqa: E402
from agents.team import play_match  # noqa: E402
from agents.training import TrainConfig, build_model, train  # noqa: E402
from agents.training_env import make_team_vec_env  # noqa: E402
from ubot_cli import train_strategy  # noqa: E402
from ubot_env.referee import MatchRules  # noqa: E402
from ubot_env.soccer import UbotSoccer2v2  # noqa: E402

TINY = dict(n_envs=2, n_steps=64, batch_size=128, n_epochs=1, match_s=2.0, eval_every=0,
            checkpoint_every=256, net_arch=[16, 16])


@pytest.mark.parametrize("bad, match", [
    ({"algorithm": "DQN"}, "algorithm"),
    ({"n_envs": 0}, "n_envs"),
    ({"total_steps": 1.5}, "total_steps"),
    ({"learning_rate": float("nan")}, "learning_rate"),
    ({"gamma": 1.5}, "gamma"),
    ({"reward": {"goals": 1.0}}, "unknown terms"),
    ({"reward": {"goal": float("inf")}}, "goal"),
    ({"prior": "champion"}, "prior"),
    ({"curriculum": [["still", 100]]}, "curriculum"),
    ({"batch_size": 10_000}, "batch_size"),
    ({"imitation_matches": 2, "prior": "baseline"}, "imitation"),
    ({"imitation_rounds": 2}, "imitation_matches"),
])
def test_bad_settings_fail_at_construction_naming_them(bad, match) -> None:
    with pytest.raises(ValueError, match=match):
        TrainConfig(**bad)


# One impossible value for every field: each must fail at construction, naming the field.
BAD_VALUE = {
    "algorithm": "DQN", "total_steps": 0, "n_envs": "4", "seed": -1, "vision": "x-ray",
    "match_s": 0.0, "relative_targets": "yes", "relative_reach": 0.0, "decision_ticks": 0,
    "goal_ends_episode": 1, "env_options": {"gravity": 9.81}, "eval_opponent": "nobody",
    "opponent": "nobody",
    "curriculum": [[10, "nobody"]], "league_every": -5,
    "league_size": 0, "league_share": 1.5, "prior": "champion", "residual_scale": [0.1] * 5,
    "critic_warmup_rollouts": 1.5, "start_from": "no/such/policy.zip", "imitation_matches": -1,
    "imitation_epochs": True, "imitation_teacher": "nobody",
    "imitation_rounds": 2, "imitation_round_matches": 0, "imitation_beta": 1.5,
    "features": "vision", "activation": "gelu",
    "reward": {"goal": "ten"}, "net_arch": [64, 0], "log_std_init": float("nan"),
    "learning_rate": -1e-3, "n_steps": 0, "batch_size": 0, "n_epochs": 0, "gamma": 0.0,
    "gae_lambda": 1.01, "clip_range": 0, "ent_coef": -0.1, "vf_coef": float("inf"),
    "max_grad_norm": 0, "target_kl": -0.01, "eval_every": -1, "eval_matches": 0,
    "eval_workers": 0, "checkpoint_every": "often", "torch_threads": 0, "update_threads": 2.0,
    "stages": [{"at": 0}], "rollout_workers": "yes",
    "match_processes": 3, "linear_backend": "mkl",
}


def test_every_field_is_checked_at_construction_naming_it() -> None:
    import dataclasses

    from controllers.param_checks import ParameterError

    assert set(BAD_VALUE) == {f.name for f in dataclasses.fields(TrainConfig)}
    for name, value in BAD_VALUE.items():
        with pytest.raises(ParameterError, match=rf"TrainConfig\.{name}\b"):
            TrainConfig(**{name: value})
    for name, value in [("opponent", 3), ("net_arch", []), ("net_arch", "256"),
                        ("curriculum", "still"), ("curriculum", [[-1, "still"]]),
                        ("reward", [1.0]), ("vision", None), ("opponent", "missing/p.zip"),
                        ("log_std_init", [-1.0] * 5), ("log_std_init", [-1.0] * 5 + [None]),
                        ("env_options", {"dribbler_level": 10}),
                        ("env_options", {"command_rate": 0}), ("env_options", []),
                        ("env_options", {"robots": ["a.json", "b.json"]}),
                        ("env_options", {"robots": "no/such/robot.json"})]:
        with pytest.raises(ParameterError, match=rf"TrainConfig\.{name}\b"):
            TrainConfig(**{name: value})


@pytest.mark.parametrize("stages, match", [
    ({"at": 100}, r"stages must be a list of tables"),
    ([100], r"stages\[0\] must be a table"),
    ([{"at": 300}, {"at": 200}], r"stages\[1\]\.at must be a step after"),
    ([{"at": 5_000_000}], r"stages\[0\]\.at .*before total_steps"),
    ([{"at": 10, "gamma": 0.9}], r"stages\[0\] has unknown settings \['gamma'\]"),
    ([{"at": 10, "learning_rate": -1.0}], r"stages\[0\]\.learning_rate must be > 0"),
    ([{"at": 10, "log_std_init": [-3.0] * 5}], r"stages\[0\]\.log_std_init must be"),
    ([{"at": 10, "reset_optimizer": "yes"}], r"stages\[0\]\.reset_optimizer must be true"),
])
def test_stages_are_checked_at_construction_naming_the_stage(stages, match) -> None:
    from controllers.param_checks import ParameterError

    with pytest.raises(ParameterError, match=rf"^TrainConfig\.{match}"):
        TrainConfig(total_steps=1000, stages=stages)
    with pytest.raises(ParameterError, match="on-policy"):
        TrainConfig(algorithm="SAC", stages=[{"at": 10}])


def test_a_stage_sets_its_settings_from_then_on_and_its_resets_once() -> None:
    config = TrainConfig(total_steps=1000, learning_rate=1e-4, eval_matches=20, stages=[
        {"at": 100, "learning_rate": 5e-5, "log_std_init": -3.0, "critic_warmup_rollouts": 2},
        {"at": 200, "eval_matches": 40, "eval_every": 50}])
    assert config.in_stage(0) is config
    first, second = config.in_stage(1), config.in_stage(2)
    assert (first.learning_rate, first.eval_matches) == (5e-5, 20)
    assert (second.learning_rate, second.eval_matches, second.eval_every) == (5e-5, 40, 50)
    assert second.log_std_init == -1.0 and second.critic_warmup_rollouts == 0  # once only
    assert [config.stages_due(s) for s in (99, 100, 250)] == [0, 1, 2]


def test_a_run_with_a_stage_changes_at_its_step_and_resumes_past_it(tmp_path) -> None:
    # a rollout is 64 steps × 2 matches × 2 robots = 256 robot-decisions, 2 updates of 128
    stage = {"at": 256, "learning_rate": 1e-5, "log_std_init": -4.0, "reset_optimizer": True,
             "critic_warmup_rollouts": 1}
    config = TrainConfig(total_steps=768, opponent="still", learning_rate=3e-4, seed=2,
                         stages=[stage], **TINY)
    out = tmp_path / "run"
    train(config, out, progress_bar=False)
    checkpoints = {int(p.stem.split("_")[1]): p for p in (out / "checkpoints").glob("*.zip")}
    # the checkpoint at 256 comes at the first rollout's last step: the stage begins after
    assert [read_policy_info(checkpoints[s])["stages_done"] for s in (256, 512, 768)] == \
        [0, 1, 1]
    assert read_policy_info(out / "final.zip")["stages_done"] == 1  # resumable from it too
    model = load_model(out / "final.zip")
    assert model.learning_rate == 1e-5 and model.lr_schedule(1.0) == 1e-5
    assert model.policy.log_std.detach().numpy() == pytest.approx(-4.0, abs=0.01)  # σ anew

    def adam_steps(model, prefix: str) -> int:
        name_of = {id(p): n for n, p in model.policy.named_parameters()}
        state = model.policy.optimizer.state
        return int(next(state[p]["step"] for g in model.policy.optimizer.param_groups
                        for p in g["params"] if name_of[id(p)].startswith(prefix)
                        and p in state))

    # a fresh Adam at 256: the critic has the 2 stage updates' 4 steps, not 6; the actor,
    # frozen for the first stage update, 2
    assert adam_steps(model, "value_net") == 4 and adam_steps(model, "action_net") == 2

    # resumed past the stage: its learning rate again, but no second reset or warm-up: the
    # same Adam goes on (the critic's 2 steps at 768, then 2 more), the actor moves at once
    resumed = tmp_path / "resumed"
    train(TrainConfig(**{**config.to_dict(), "total_steps": 1024}), resumed,
          resume=checkpoints[768], progress_bar=False)
    again = load_model(resumed / "final.zip")
    assert again.learning_rate == 1e-5
    assert adam_steps(load_model(checkpoints[768]), "value_net") == 2
    assert adam_steps(again, "value_net") == 4 and adam_steps(again, "action_net") == 2
    # resumed before the stage began: it begins then, as in the run that went through
    redo = tmp_path / "redo"
    train(config, redo, resume=checkpoints[256], progress_bar=False)
    assert load_model(redo / "final.zip").policy.log_std.detach().numpy() == \
        pytest.approx(-4.0, abs=0.01)


def test_a_config_is_checked_without_loading_torch() -> None:
    import subprocess
    import sys

    code = ("import sys; from agents.training import TrainConfig; TrainConfig(n_envs=2); "
            "print('torch' in sys.modules, 'stable_baselines3' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.split() == ["False", "False"]


def test_a_new_run_never_writes_into_another_runs_folder(tmp_path) -> None:
    from controllers.param_checks import ParameterError

    config = TrainConfig(total_steps=128, opponent="still", **{**TINY, "checkpoint_every": 0})
    train(config, tmp_path / "run", progress_bar=False)
    before = {p: p.stat().st_mtime_ns for p in (tmp_path / "run").rglob("*")}
    with pytest.raises(ParameterError, match="another training run"):
        train(config, tmp_path / "run", progress_bar=False)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    with pytest.raises(ParameterError, match="not empty"):
        train(config, tmp_path / "mine", progress_bar=False, overwrite=True)
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "run").rglob("*")} == before
    first = json.loads((tmp_path / "run" / "run.json").read_text())["id"]
    (tmp_path / "run" / "mine.txt").write_text("not the run's")
    train(config, tmp_path / "run", progress_bar=False, overwrite=True)
    assert json.loads((tmp_path / "run" / "run.json").read_text())["id"] != first
    assert (tmp_path / "run" / "mine.txt").read_text() == "not the run's"


def test_resume_refuses_what_the_model_fixed_and_names_the_path(tmp_path) -> None:
    from agents.training import resume_point, resumed_config
    from controllers.param_checks import ParameterError

    with pytest.raises(ParameterError, match="nowhere"):
        resume_point(tmp_path / "nowhere")
    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    (tmp_path / "run" / "config.json").write_text(json.dumps(TrainConfig(**TINY).to_dict()))
    (tmp_path / "run" / "run.json").write_text("{}")
    with pytest.raises(ParameterError, match="no checkpoint"):
        resume_point(tmp_path / "run")
    for step in (256, 1024, 512):
        (tmp_path / "run" / "checkpoints" / f"model_{step}_steps.zip").write_bytes(b"")
    point = resume_point(tmp_path / "run")
    assert point.step == 1024 and point.checkpoint.name == "model_1024_steps.zip"
    assert resumed_config(point, {"total_steps": 4096}).net_arch == [16, 16]
    with pytest.raises(ParameterError, match="net_arch"):
        resumed_config(point, {"net_arch": [8]})
    assert resumed_config(point, {"net_arch": [16, 16]}).net_arch == [16, 16]  # unchanged: ok


def test_config_reads_toml_with_overrides_and_refuses_unknown_keys(tmp_path) -> None:
    path = tmp_path / "run.toml"
    path.write_text('[train]\nalgorithm = "A2C"\nn_envs = 3\nreward = { goal = 5.0 }\n')
    config = TrainConfig.from_file(path, n_envs=2)
    assert (config.algorithm, config.n_envs, config.reward) == ("A2C", 2, {"goal": 5.0})
    with pytest.raises(ValueError, match="unknown training settings"):
        TrainConfig.from_dict({"learning_rat": 1e-3})
    assert TrainConfig.from_dict(config.to_dict()) == config


def test_curriculum_gives_opponents_by_step() -> None:
    config = TrainConfig(curriculum=[[100, "still"], [200, "random"]], opponent="baseline")
    assert [config.opponent_at(s) for s in (0, 99, 100, 250)] == [
        "still", "still", "random", "baseline"]


def test_smoke_run_saves_resumes_loads_and_plays(tmp_path) -> None:
    out = tmp_path / "run"
    config = TrainConfig(total_steps=512, opponent="random", seed=3, **TINY)
    summary = train(config, out, progress_bar=False)
    assert summary["steps"] == 512
    for name in ("final.zip", "config.json", "summary.json"):
        assert (out / name).is_file()
    checkpoints = sorted((out / "checkpoints").glob("*.zip"))
    assert len(checkpoints) == 2  # every 256 steps
    assert list((out / "tb").glob("run_*/events*")), "TensorBoard logs"
    info = read_policy_info(out / "final.zip")
    assert info["algorithm"] == "PPO" and info["steps"] == 512 and info["prior"] is None

    # resume from a checkpoint: the step count carries on
    more = TrainConfig(total_steps=768, opponent="random", seed=3, **TINY)
    resumed = train(more, out, resume=checkpoints[0], progress_bar=False)
    assert resumed["steps"] == 768

    # the policy file plays a short match as a team
    env = UbotSoccer2v2(rules=MatchRules(duration_s=2.0))
    result = play_match(env, make_team(str(out / "final.zip")), make_team("baseline"), seed=1)
    assert result.match_time_s == 2.0


def test_every_env_setting_reaches_the_env_and_the_policy_file(tmp_path) -> None:
    config = TrainConfig(total_steps=256, opponent="still", relative_targets=True,
                         relative_reach=0.6, decision_ticks=4, goal_ends_episode=True,
                         **TINY)
    kwargs = config.env_kwargs()
    assert kwargs["relative_targets"] is True and kwargs["relative_reach"] == 0.6
    assert kwargs["decision_ticks"] == 4 and kwargs["rules"].goal_ends_episode
    env = UbotSoccer2v2(**{k: v for k, v in kwargs.items()
                           if k not in ("prior", "residual_scale")})  # TeamEnv's own
    assert env.codec.relative and env.decision_ms == 80
    out = tmp_path / "run"
    train(config, out, progress_bar=False)
    info = read_policy_info(out / "final.zip")
    assert info["relative_targets"] is True and info["relative_reach"] == 0.6
    assert info["decision_s"] == pytest.approx(0.08)
    # a match it plays is set up as it was trained (relative targets, 80 ms decisions)
    from agents.evaluation_matches import match_env_settings

    team = make_team(str(out / "final.zip"))
    assert match_env_settings(team) == {"relative_targets": True, "relative_reach": 0.6,
                                        "decision_ticks": 4}


def test_the_evaluations_play_the_training_opponent_unless_told() -> None:
    assert TrainConfig(opponent="still").eval_team == "still"
    assert TrainConfig(curriculum=[[1000, "still"]], opponent="random").eval_team == "random"
    assert TrainConfig(opponent="self").eval_team == "baseline"
    assert TrainConfig(opponent="still", eval_opponent="baseline").eval_team == "baseline"


def test_a_run_may_start_from_a_policy_file_with_noise_per_action_dimension(tmp_path) -> None:
    first = TrainConfig(total_steps=128, opponent="still", **TINY)
    train(first, tmp_path / "a", progress_bar=False)
    noise = [-3.0, -3.0, -2.5, -2.0, -2.0, -1.0]
    config = TrainConfig(total_steps=128, opponent="still", log_std_init=noise,
                         start_from=str(tmp_path / "a" / "final.zip"), **TINY)
    venv = make_team_vec_env(2, "still", subprocess=False, **config.env_kwargs())
    model = build_model(config, venv, None)
    venv.close()
    stored = load_model(tmp_path / "a" / "final.zip").policy.state_dict()
    for name, value in model.policy.state_dict().items():
        if name == "log_std":
            assert value.tolist() == pytest.approx(noise)
        else:
            assert torch.equal(value, stored[name]), name
    with pytest.raises(ValueError, match="no imitation_matches"):
        TrainConfig(start_from=str(tmp_path / "a" / "final.zip"), imitation_matches=2)
    other = TrainConfig(**{**TINY, "net_arch": [8]}, start_from=config.start_from)
    venv = make_team_vec_env(2, "still", subprocess=False, **other.env_kwargs())
    with pytest.raises(ValueError, match="start_from: .* another network"):
        build_model(other, venv, None)
    venv.close()


def test_the_env_options_reach_the_training_matches(tmp_path) -> None:
    from ubot_env.params import RobotParams
    from ubot_env.sysid import robot_file

    path = tmp_path / "robot.json"
    path.write_text(robot_file.robot_file_text(RobotParams()))
    config = TrainConfig(opponent="still", env_options={
        "dribbler_level": 4, "command_rate": 30, "warmup_ticks": 2, "robots": [str(path)]},
        **TINY)
    kwargs = config.env_kwargs()
    assert (kwargs["dribbler_level"], kwargs["command_rate"], kwargs["warmup_ticks"]) == \
        (4, 30, 2)
    assert kwargs["robots"] == str(path)  # one file: every robot is that robot
    from agents.training_env import TeamEnv

    match = TeamEnv(opponent="still", **kwargs).match
    assert (match.dribbler_level, match.warmup_ticks) == (4, 2)
    assert match._arena_args["command_rate"] == 30
    assert match._arena_args["robots"] == [robot_file.read_robot_file(path)] * 4


def test_critic_warmup_leaves_the_actor_alone(tmp_path) -> None:
    config = TrainConfig(total_steps=256, opponent="still", critic_warmup_rollouts=10,
                         **TINY)
    venv = make_team_vec_env(2, "still", subprocess=False, **config.env_kwargs())
    before = build_model(config, venv, None).policy.state_dict()
    venv.close()
    train(config, tmp_path, progress_bar=False)
    after = load_model(tmp_path / "final.zip").policy.state_dict()
    for name, value in before.items():
        changed = not torch.equal(value, after[name])
        actor = name.startswith(("action_net", "mlp_extractor.policy_net", "log_std"))
        if actor:
            assert not changed, f"{name} moved during the critic warm-up"
    assert any(not torch.equal(before[n], after[n]) for n in before if n.startswith("value_net"))


def test_behaviour_cloning_fits_the_baselines_actions(tmp_path) -> None:
    demos = collect_demonstrations(1, seed=2, duration_s=3.0, workers=1)
    assert len(demos) == 4 * 30  # four robots, 30 decisions
    assert np.all(np.abs(demos.actions) <= 1)
    demos.save(tmp_path / "demos.npz")
    again = Demonstrations.load(tmp_path / "demos.npz")
    np.testing.assert_array_equal(again.observations, demos.observations)
    config = TrainConfig(**TINY)
    venv = make_team_vec_env(1, "still", subprocess=False, **config.env_kwargs())
    model = build_model(config, venv, None)
    venv.close()
    losses = []
    clone_into(model.policy, demos, epochs=30, batch_size=32, learning_rate=3e-3, validation=0.0,
               progress=lambda e, n, train_loss, val: losses.append(train_loss))
    assert losses[-1] < 0.5 * losses[0]


def test_dagger_labels_the_learners_states(tmp_path) -> None:
    config = TrainConfig(**TINY)
    venv = make_team_vec_env(1, "still", subprocess=False, **config.env_kwargs())
    model = build_model(config, venv, None)
    venv.close()
    from agents.learned import save_policy

    path = save_policy(model, tmp_path / "learner.zip", **config.policy_info())
    demos = collect_demonstrations(1, seed=2, duration_s=2.0, workers=1, learner=str(path))
    assert len(demos) == 4 * 20
    with pytest.raises(ValueError, match="beta"):
        collect_demonstrations(1, beta=2.0)


def test_a_pure_recipe_clones_with_dagger_on_ego_features_and_plays(tmp_path) -> None:
    # The pure recipe's path in small: relative targets, robot-centred features, ReLU, a
    # clone of the baseline refined by a DAgger round, evaluated, then PPO; it plays.
    config = TrainConfig(total_steps=256, relative_targets=True, relative_reach=1.5,
                         features="ego", activation="relu", imitation_matches=1,
                         imitation_epochs=2, imitation_rounds=1, imitation_round_matches=1,
                         eval_matches=1, eval_workers=1,
                         **{**TINY, "eval_every": 100_000, "match_s": 3.0})
    out = tmp_path / "run"
    train(config, out, progress_bar=False)
    report = json.loads((out / "imitation.json").read_text())
    assert report["samples"] == 2 * 4 * 30 and len(report["rounds"]) == 1
    assert report["rounds"][0]["evaluation"]["score_rate"] >= 0.0
    assert (out / "imitation" / "round_0.zip").is_file()
    # the clone RL started from is kept and evaluated too: the learning curve's first point
    assert report["final"]["evaluation"]["score_rate"] >= 0.0
    assert (out / "imitation" / "final.zip").is_file()
    model = load_model(out / "final.zip")
    from agents.ego_features import EgoFeatures

    assert isinstance(model.policy.features_extractor, EgoFeatures)
    assert isinstance(model.policy.mlp_extractor.policy_net[1], torch.nn.ReLU)
    env = UbotSoccer2v2(relative_targets=True, relative_reach=1.5,
                        rules=MatchRules(duration_s=1.0))
    result = play_match(env, make_team(str(out / "final.zip")), make_team("baseline"), seed=3)
    assert result is not None


def test_another_teacher_labels_in_the_learners_codec() -> None:
    # A teacher other than the baseline plays with its own (absolute) codec; its labels come
    # in the learner's codec, offsets from the robot's own reported pose. With the baseline
    # as that teacher, the labels are the baseline's own relative labels wherever the
    # absolute codec did not clip its target.
    relative = collect_demonstrations(1, seed=4, duration_s=1.0, workers=1,
                                      relative_targets=True, relative_reach=1.5)
    taught = collect_demonstrations(1, seed=4, duration_s=1.0, workers=1, teacher="random",
                                    relative_targets=True, relative_reach=1.5)
    assert taught.observations.shape == relative.observations.shape
    assert np.all(np.abs(taught.actions) <= 1.0)
    with pytest.raises(ValueError, match="nobody"):
        collect_demonstrations(1, teacher="nobody")


def test_a_teachers_command_becomes_an_offset_from_the_robots_reported_pose() -> None:
    import math

    from agents.imitation import relabel
    from teamserver.observation import OBS_INDEX, OBS_SIZE, ActionCodec, TeamCommand
    from ubot_env.params import FieldParams

    field = FieldParams()
    obs = np.zeros(OBS_SIZE, np.float32)
    for key, value in (("self_status_x", 0.5), ("self_status_y", 0.2),
                       ("self_status_cos", math.cos(0.3)), ("self_status_sin", math.sin(0.3))):
        obs[OBS_INDEX[key]] = value
    absolute, relative = ActionCodec(field), ActionCodec(field, True, 1.5)
    action = absolute.encode(TeamCommand(1.0, -0.1, 0.5, "on_ball", 7, True))
    label = relative.decode(relabel(action, obs, absolute, relative))
    assert (label.x, label.y, label.theta) == pytest.approx((0.5, -0.3, 0.2), abs=1e-6)
    assert (label.kick, label.kick_force, label.dribbler) == ("on_ball", 7, True)


def test_imitation_labels_are_read_as_the_policy_reads_its_actions() -> None:
    # With relative targets, the baseline's labels are offsets from the robot's own pose.
    absolute = collect_demonstrations(1, seed=4, duration_s=1.0, workers=1)
    relative = collect_demonstrations(1, seed=4, duration_s=1.0, workers=1,
                                      relative_targets=True, relative_reach=1.5)
    # the baseline plays with absolute targets either way: the same match, labelled twice
    np.testing.assert_array_equal(absolute.observations, relative.observations)
    assert not np.allclose(absolute.actions[:, :2], relative.actions[:, :2])
    np.testing.assert_array_equal(absolute.actions[:, 3:], relative.actions[:, 3:])


def test_train_strategy_script_runs_from_flags_and_a_file(tmp_path) -> None:
    config = tmp_path / "c.toml"
    config.write_text("[train]\nn_envs = 2\nn_steps = 64\nbatch_size = 128\nn_epochs = 1\n"
                      "match_s = 2.0\nnet_arch = [8]\ncheckpoint_every = 0\n")
    summary = train_strategy.main(["--config", str(config), "--out", str(tmp_path / "o"),
                                   "--total-steps", "256", "--opponent", "still",
                                   "--eval-every", "0", "--set", "ent_coef=0.01",
                                   "--no-progress"])
    assert summary["steps"] == 256
    saved = json.loads((tmp_path / "o" / "config.json").read_text())
    assert saved["ent_coef"] == 0.01 and saved["opponent"] == "still"
    with pytest.raises(SystemExit):
        train_strategy.main(["--set", "novalue"])
