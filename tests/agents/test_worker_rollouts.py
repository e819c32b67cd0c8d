"""Rollouts played in the match processes (agents.worker_rollouts): what fills the rollout
buffer is what the policy did, step by step and robot by robot, and a run trains, saves,
resumes and logs as SB3's own loop does."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="needs the train extra (stable_baselines3)")
import torch  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

from agents.learned import load_model  # noqa: E402
from agents.training import TrainConfig, build_model, train  # noqa: E402
from agents.training_env import make_team_vec_env  # noqa: E402
from agents.worker_rollouts import use_rollout_workers  # noqa: E402

TINY = dict(n_envs=2, n_steps=32, batch_size=64, n_epochs=1, match_s=2.0, eval_every=0,
            checkpoint_every=0, net_arch=[16, 16])


class Seen(BaseCallback):
    """What the callbacks are given, step by step."""

    def _on_training_start(self) -> None:
        self.steps, self.dones, self.robots = [], [], []

    def _on_step(self) -> bool:
        self.steps.append(self.num_timesteps)
        self.dones.append(np.asarray(self.locals["dones"]).copy())
        self.robots.append([info["robot"] for info in self.locals["infos"]])
        return True


def _model(config: TrainConfig, subprocess: bool, processes: int | None = None):
    venv = make_team_vec_env(config.n_envs, "still", seed=4, subprocess=subprocess,
                             processes=processes, **config.env_kwargs())
    return use_rollout_workers(build_model(config, venv, None)), venv


@pytest.mark.parametrize("subprocess, processes", [(False, None), (True, None), (True, 1)])
def test_the_buffer_holds_what_the_policy_did_robot_by_robot(subprocess, processes) -> None:
    config = TrainConfig(total_steps=128, opponent="still", **TINY)
    model, venv = _model(config, subprocess, processes)
    seen = Seen()
    model.learn(128, callback=seen)  # one rollout: 32 steps × 4 robots, then an update
    buffer = model.rollout_buffer
    venv.close()
    assert seen.steps == list(range(4, 132, 4))  # four robot-decisions a step
    assert all(r == [0, 1, 0, 1] for r in seen.robots)
    # a 2 s match is 20 decisions: each robot's episode ends at steps 20 (and starts again)
    done_steps = [t for t, d in enumerate(seen.dones) if d.all()]
    assert done_steps == [19]
    starts = buffer.episode_starts  # (step, robot): the update flattens the others only
    assert starts.shape == (32, 4) and starts[0].all() and starts[20].all()
    assert not starts[1:20].any() and not starts[21:].any()
    assert len(model.ep_info_buffer) == 4 and all(e["l"] == 20 for e in model.ep_info_buffer)
    assert buffer.observations.shape == (128, buffer.obs_shape[0])  # flattened robot by robot


@pytest.mark.parametrize("subprocess, processes, played_in", [
    (False, None, "numpy"), (True, 1, "numpy"), (False, None, "torch")])
def test_values_and_log_probabilities_are_the_collecting_policys(subprocess, processes,
                                                                 played_in,
                                                                 monkeypatch) -> None:
    # (True, 1): both matches in one process, one forward pass for their four robots;
    # "torch": a policy agents.numpy_policy does not know, played through torch
    if played_in == "torch":
        import agents.numpy_policy

        monkeypatch.setattr(agents.numpy_policy, "numpy_policy", lambda policy: None)
    config = TrainConfig(total_steps=128, opponent="still", **{**TINY, "n_epochs": 1})
    model, venv = _model(config, subprocess, processes)
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model._setup_learn(128, None)
    from stable_baselines3.common.callbacks import CallbackList

    callback = CallbackList([])
    callback.init_callback(model)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, config.n_steps)
    buffer = model.rollout_buffer
    for name, value in model.policy.state_dict().items():
        assert torch.equal(value, before[name])  # collecting changes no weight
    obs = torch.as_tensor(buffer.observations.reshape(-1, buffer.obs_shape[0]))
    actions = torch.as_tensor(buffer.actions.reshape(-1, 6))
    with torch.no_grad():
        values, log_prob, _ = model.policy.evaluate_actions(obs, actions)
    np.testing.assert_allclose(buffer.values.reshape(-1), values.numpy().reshape(-1),
                               rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(buffer.log_probs.reshape(-1), log_prob.numpy(), rtol=1e-5,
                               atol=1e-5)
    # rows are robots, steps follow one another: a robot's next observation is where it
    # went (the still opponents and the ball do not move, so each robot's row changes)
    assert not np.array_equal(buffer.observations[0], buffer.observations[1])
    venv.close()


def test_a_run_in_the_workers_trains_saves_and_resumes(tmp_path) -> None:
    config = TrainConfig(total_steps=256, opponent="still", rollout_workers=True, seed=5,
                         match_processes=1, **{**TINY, "checkpoint_every": 128})
    out = tmp_path / "run"
    summary = train(config, out, progress_bar=False)
    assert summary["steps"] == 256
    model = load_model(out / "final.zip")  # a plain policy file: no collector saved in it
    assert "collect_rollouts" not in vars(model)
    again = train(TrainConfig(**{**config.to_dict(), "total_steps": 384}), out,
                  resume=out, progress_bar=False)
    assert again["steps"] == 384
    # the same seed gives the same run
    other = tmp_path / "other"
    train(config, other, progress_bar=False)
    first, second = (load_model(p / "checkpoints" / "model_256_steps.zip").policy.state_dict()
                     for p in (out, other))
    assert all(torch.equal(first[k], second[k]) for k in first)
    with pytest.raises(ValueError, match="rollout_workers.*on-policy"):
        TrainConfig(algorithm="SAC", rollout_workers=True)


def test_rollout_workers_need_the_matches_of_make_team_vec_env() -> None:
    import gymnasium
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    model = PPO("MlpPolicy", DummyVecEnv([lambda: gymnasium.make("Pendulum-v1")]), n_steps=64)
    with pytest.raises(ValueError, match="SharedPolicyVecEnv"):
        use_rollout_workers(model)


def test_self_play_rollouts_in_the_workers_give_four_robots_a_match(tmp_path) -> None:
    config = TrainConfig(total_steps=256, opponent="self", rollout_workers=True,
                         **{**TINY, "n_envs": 1})
    venv = make_team_vec_env(1, "self", seed=1, subprocess=False, **config.env_kwargs())
    model = use_rollout_workers(build_model(config, venv, None))
    seen = Seen()
    model.learn(128, callback=seen)
    assert seen.steps[:2] == [4, 8] and seen.robots[0] == [0, 1, 2, 3]
    assert model.rollout_buffer.observations.shape == (128, venv.observation_space.shape[0])
    venv.close()
