"""TorchRL and SuperSuit train on the 2v2 env (issue 20; the ``ecosystem`` extra)."""

import pytest

torchrl = pytest.importorskip("torchrl", reason="needs the ecosystem extra (torchrl)")
supersuit = pytest.importorskip("supersuit", reason="needs the ecosystem extra (supersuit)")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from ubot_env.referee import MatchRules  # noqa: E402
from ubot_env.soccer import parallel_env  # noqa: E402


def test_torchrl_wraps_and_rolls_out_with_the_state() -> None:
    from torchrl.envs import PettingZooWrapper

    env = PettingZooWrapper(env=parallel_env(info_format="flat", rules=MatchRules(duration_s=1.0)),
                            use_mask=False, return_state=True, seed=0)
    assert set(env.group_map) == {"blue", "yellow"}
    td = env.rollout(15, break_when_any_done=False)
    assert td["next", "state"].shape == (15, 35)
    assert td["next", "blue", "observation"].shape == (15, 2, 49)
    assert td["next", "blue", "info", "reward_energy"].shape == (15, 2)
    assert td["next", "done"].any()  # a 1 s match ends at step 10; the rollout went on
    assert torch.isfinite(td["next", "yellow", "reward"]).all()


def test_torchrl_mappo_runs_two_updates() -> None:
    """TorchRL's multi-agent PPO tutorial, tiny: shared actor, centralised critic on state()."""
    from tensordict.nn import NormalParamExtractor, TensorDictModule
    from torch import nn
    from torchrl.collectors import Collector
    from torchrl.envs import PettingZooWrapper
    from torchrl.envs.utils import MarlGroupMapType
    from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhNormal
    from torchrl.objectives import ClipPPOLoss, ValueEstimators

    torch.manual_seed(0)
    env = PettingZooWrapper(env=parallel_env(info_format="flat", rules=MatchRules(duration_s=5.0)),
                            use_mask=False, return_state=True, seed=0,
                            group_map=MarlGroupMapType.ALL_IN_ONE_GROUP)
    n, obs_dim = 4, 49
    spec = env.full_action_spec_unbatched[env.action_key]
    actor_net = nn.Sequential(
        MultiAgentMLP(obs_dim, 2 * 6, n_agents=n, centralised=False, share_params=True,
                      depth=1, num_cells=16, activation_class=nn.Tanh),
        NormalParamExtractor())
    policy = ProbabilisticActor(
        TensorDictModule(actor_net, in_keys=[("agents", "observation")],
                         out_keys=[("agents", "loc"), ("agents", "scale")]),
        in_keys=[("agents", "loc"), ("agents", "scale")], out_keys=[env.action_key],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": spec.space.low, "high": spec.space.high},
        return_log_prob=True)
    critic_net = nn.Sequential(nn.Linear(35, 16), nn.Tanh(), nn.Linear(16, n),
                               nn.Unflatten(-1, (n, 1)))
    critic = TensorDictModule(critic_net, in_keys=["state"],
                              out_keys=[("agents", "state_value")])
    loss = ClipPPOLoss(actor_network=policy, critic_network=critic, entropy_coeff=1e-3)
    loss.set_keys(reward=env.reward_key, action=env.action_key,
                  value=("agents", "state_value"), done=("agents", "done"),
                  terminated=("agents", "terminated"))
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.9)
    optim = torch.optim.Adam(loss.parameters(), 3e-4)
    collector = Collector(env, policy, frames_per_batch=60, total_frames=120)
    before = [p.detach().clone() for p in loss.parameters()]
    updates = 0
    for data in collector:
        with torch.no_grad():
            loss.value_estimator(data, params=loss.critic_network_params,
                                 target_params=loss.target_critic_network_params)
        out = loss(data.reshape(-1))
        total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
        assert torch.isfinite(total)
        optim.zero_grad()
        total.backward()
        optim.step()
        updates += 1
    collector.shutdown()
    assert updates == 2
    assert any(not torch.equal(a, b) for a, b in zip(before, loss.parameters(), strict=True))


@pytest.mark.parametrize("num_cpus", [1, 2])  # 2: the env goes pickled to worker processes
def test_supersuit_vector_envs_train_sb3_ppo(num_cpus: int) -> None:
    from stable_baselines3 import PPO

    venv = supersuit.pettingzoo_env_to_vec_env_v1(parallel_env(rules=MatchRules(duration_s=2.0)))
    venv = supersuit.concat_vec_envs_v1(venv, num_vec_envs=2, num_cpus=num_cpus,
                                        base_class="stable_baselines3")
    assert venv.num_envs == 8  # 2 copies of the env, 4 agents each
    # No seed=: PPO would call venv.seed(), which SuperSuit's SB3 wrapper lacks; the env
    # seeds itself at its first reset.
    torch.manual_seed(0)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1,
                policy_kwargs={"net_arch": [16]}, device="cpu")
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=2 * 16 * 8)  # two updates; a 2 s match ends within them
    assert model.num_timesteps == 256
    assert any(not torch.equal(a, b) for a, b in zip(before, model.policy.parameters(),
                                                     strict=True))
    venv.close()
    assert np.isfinite(model.policy.log_std.detach().numpy()).all()
