"""The training run's callbacks alone (agents.callbacks), on a stand-in model: what each
logs, freezes, assigns, saves and keeps."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="the callbacks are SB3's: the train extra")
import torch  # noqa: E402
from stable_baselines3.common.logger import Logger  # noqa: E402

from agents import callbacks as cb  # noqa: E402
from ubot_env.rewards import REWARD_TERMS  # noqa: E402


class FakeVecEnv:
    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def env_method(self, name, *args, indices=None):
        self.calls.append((name, args, tuple(indices)))


class FakeModel:
    """What the callbacks touch of an SB3 model: logger, env, step count, policy."""

    def __init__(self) -> None:
        self.logger = Logger(folder=None, output_formats=[])
        self.env = FakeVecEnv()
        self.num_timesteps = 0
        self.policy = torch.nn.ModuleDict({
            "action_net": torch.nn.Linear(2, 2), "value_net": torch.nn.Linear(2, 1)})

    def get_env(self):
        return self.env


def _start(callback, model: FakeModel) -> None:
    callback.init_callback(model)
    callback.on_training_start({}, {})


def _steps(callback, model: FakeModel, to: int, **locals_) -> None:
    model.num_timesteps = to
    callback.update_locals(locals_)
    callback.on_step()


def test_reward_terms_logs_means_and_recent_matches() -> None:
    model, callback = FakeModel(), cb.RewardTerms()
    _start(callback, model)
    terms = np.arange(len(REWARD_TERMS), dtype=float)
    infos = [{"reward_terms": terms, "robot": 0, "score": (2, 1)},
             {"reward_terms": 3 * terms, "robot": 1, "score": (2, 1)}]
    _steps(callback, model, 2, infos=infos, dones=[True, True])  # robot 1's end not counted
    callback.on_rollout_end()
    logged = model.logger.name_to_value
    assert logged[f"reward_terms/{REWARD_TERMS[1]}"] == pytest.approx(2.0)  # (1 + 3) / 2
    assert logged["train_matches/score_rate"] == 1.0 and logged["train_matches/played"] == 1
    assert logged["train_matches/goals_for"] == 2.0 and callback.count == 0


def test_critic_warmup_freezes_the_actor_for_its_rollouts_only() -> None:
    model, callback = FakeModel(), cb.CriticWarmup(rollouts=2)
    callback.ACTOR = ("action_net",)
    _start(callback, model)
    actor, critic = model.policy["action_net"].weight, model.policy["value_net"].weight
    assert not actor.requires_grad and critic.requires_grad
    callback.on_rollout_end()  # 1 of 2 warm-up updates follows
    callback.on_rollout_end()  # 2 of 2
    assert not actor.requires_grad
    callback.on_rollout_end()  # the first real update follows
    assert actor.requires_grad and callback.frozen == []


def test_opponents_follow_the_curriculum_and_grow_a_league(tmp_path) -> None:
    saved: list[Path] = []

    def save(model, path: Path) -> Path:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"policy")
        saved.append(path)
        return path

    model = FakeModel()
    callback = cb.Opponents(lambda step: "still" if step < 100 else "baseline", n_envs=2,
                            robots_per_match=2, league_dir=tmp_path / "league",
                            league_every=150, league_share=0.0, league_size=1, seed=0,
                            start_step=0, save=save)
    _start(callback, model)
    assert model.env.calls == [("set_opponent", ("still",), (0,)),
                               ("set_opponent", ("still",), (2,))]
    _steps(callback, model, 120)
    callback.on_rollout_end()  # the curriculum moved on; no snapshot yet (150)
    assert [c[1][0] for c in model.env.calls[2:]] == ["baseline", "baseline"]
    _steps(callback, model, 160)
    callback.on_rollout_end()
    assert [p.name for p in saved] == ["snapshot_0000000160.zip"]
    assert callback.league == [str(saved[0])] and callback.next_snapshot == 300
    assert len(model.env.calls) == 4  # unchanged choices are not sent again
    callback.league_share = 1.0  # now every match plays the league member
    callback.on_rollout_end()
    assert [c[1][0] for c in model.env.calls[4:]] == [str(saved[0])] * 2


def test_evaluation_keeps_history_and_the_best(tmp_path) -> None:
    rates = iter([0.4, 0.7, 0.5])
    saved: list[str] = []

    def evaluate(path: Path):
        rate = next(rates)
        overall = SimpleNamespace(score_rate=rate, win_rate=rate, goals_for_per_match=1.0,
                                  goals_against_per_match=0.5)
        return SimpleNamespace(overall=overall, score_interval=(rate - 0.1, rate + 0.1))

    def save(model, path: Path) -> Path:
        saved.append(path.name)
        return path

    def write_json(path: Path, data) -> None:
        path.write_text(json.dumps(data))

    (tmp_path / "evaluations.json").write_text(json.dumps(
        [{"step": 100, "score_rate": 0.2}, {"step": 300, "score_rate": 0.9}]))
    model = FakeModel()
    callback = cb.Evaluation(evaluate, every=100, out=tmp_path, start_step=200, save=save,
                             write_json=write_json, opponent="still")
    assert callback.history == [{"step": 100, "score_rate": 0.2}]  # after 200: played again
    assert callback.next_eval == 300
    _start(callback, model)
    for step in (250, 300, 400, 500):
        _steps(callback, model, step)
        callback.on_rollout_end()
    history = json.loads((tmp_path / "evaluations.json").read_text())
    assert [h["step"] for h in history] == [100, 300, 400, 500]
    assert [h["score_rate"] for h in history[1:]] == [0.4, 0.7, 0.5]
    assert saved == ["latest.zip", "best.zip", "latest.zip", "best.zip", "latest.zip"]
    assert model.logger.name_to_value["eval_vs_still/score_rate"] == 0.5  # whom it played
    assert history[-1]["opponent"] == "still"


def test_checkpoints_once_per_interval_crossed() -> None:
    written: list[int] = []
    model = FakeModel()
    callback = cb.Checkpoints(lambda m: written.append(m.num_timesteps), every=100,
                              start_step=250)
    _start(callback, model)
    for step in (260, 299, 300, 310, 650):
        _steps(callback, model, step)
    assert written == [300, 650] and callback.next == 700
