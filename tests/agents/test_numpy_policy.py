"""The rollout step in numpy (agents.numpy_policy): what a match process plays is the torch
policy's arithmetic: its features, actions' means, values and log-probabilities; a policy it
does not know is left to torch."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="needs the train extra (stable_baselines3)")
import torch  # noqa: E402

from agents.ego_features import NUMPY, TORCH, ego_features  # noqa: E402
from agents.numpy_policy import numpy_policy  # noqa: E402
from agents.training import TrainConfig, build_model  # noqa: E402
from agents.training_env import make_team_vec_env  # noqa: E402
from teamserver.observation import OBS_SIZE  # noqa: E402


def _policy(**settings):
    config = TrainConfig(n_envs=1, net_arch=[32, 32], **settings)
    venv = make_team_vec_env(1, "still", seed=0, subprocess=False, **config.env_kwargs())
    model = build_model(config, venv, None)
    venv.close()
    with torch.no_grad():  # weights away from SB3's start (its heads start near zero)
        generator = torch.Generator().manual_seed(3)
        for parameter in model.policy.parameters():
            parameter.add_(0.3 * torch.randn(parameter.shape, generator=generator))
    return model.policy


def _observations(rows: int, width: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(rows, width)).astype(np.float32)


@pytest.mark.parametrize("settings", [dict(features="ego", activation="relu"),
                                      dict(features="plain", activation="tanh"),
                                      dict(features="plain", activation="relu",
                                           relative_targets=True)])
def test_the_numpy_step_is_the_torch_policys_arithmetic(settings) -> None:
    policy = _policy(**settings)
    fast = numpy_policy(policy)
    assert fast is not None
    obs = _observations(8, policy.observation_space.shape[0])
    actions, values, log_probs = fast.step(obs, np.random.default_rng(1))
    assert actions.shape == (8, 6) and values.shape == (8,) and log_probs.shape == (8,)
    assert actions.dtype == values.dtype == log_probs.dtype == np.float32
    with torch.no_grad():
        t_obs = torch.as_tensor(obs)
        t_values, t_log_probs, _ = policy.evaluate_actions(t_obs, torch.as_tensor(actions))
        mean = policy.get_distribution(t_obs).distribution.mean.numpy()
        t_features = policy.extract_features(t_obs, policy.features_extractor).numpy()
    np.testing.assert_allclose(fast.features(obs), t_features, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(values, t_values.numpy().reshape(-1), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(log_probs, t_log_probs.numpy(), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(fast.values(obs), values, rtol=0, atol=0)
    # the draw: the mean plus σ times the generator's standard normals
    std = policy.log_std.detach().exp().numpy()
    noise = np.random.default_rng(1).standard_normal((8, 6), dtype=np.float32)
    np.testing.assert_allclose(actions, mean + std * noise, rtol=1e-5, atol=1e-5)
    again, _, _ = fast.step(obs, np.random.default_rng(1))
    assert np.array_equal(actions, again)  # the same seed, the same actions


def test_ego_features_in_numpy_match_torchs_to_its_square_roots() -> None:
    policy = _policy(features="ego", activation="relu")
    extractor = policy.features_extractor
    args = (extractor.half_length, extractor._own, extractor._x, extractor._y)
    obs = _observations(64, OBS_SIZE, seed=5) * np.float32(2.0)
    obs[3, 7], obs[9, 0], obs[11, 20] = np.nan, np.inf, -0.0
    scale = extractor.scale.numpy()
    in_numpy = ego_features(obs, scale, *args, NUMPY)
    with torch.no_grad():
        in_torch = ego_features(torch.as_tensor(obs), extractor.scale, *args, TORCH).numpy()
        forward = extractor(torch.as_tensor(obs)).numpy()
    assert np.array_equal(in_torch, forward, equal_nan=True)  # EgoFeatures is that function
    assert np.array_equal(np.isnan(in_numpy), np.isnan(in_torch))
    np.testing.assert_allclose(in_numpy, in_torch, rtol=1e-6, atol=1e-7)
    # the observation passes through untouched; the rest differs only by torch's roots
    assert np.array_equal(in_numpy[:, :OBS_SIZE], obs, equal_nan=True)
    one = ego_features(obs[0], scale, *args, NUMPY)  # a single row, no batch axis
    assert np.array_equal(one, in_numpy[0])


def test_a_policy_it_does_not_know_is_left_to_torch() -> None:
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class Doubled(BaseFeaturesExtractor):
        def __init__(self, space) -> None:
            super().__init__(space, features_dim=int(space.shape[0]))

        def forward(self, observations):
            return 2.0 * observations

    import gymnasium

    env = gymnasium.make("Pendulum-v1")
    assert numpy_policy(PPO("MlpPolicy", env, n_steps=64).policy) is not None
    assert numpy_policy(PPO("MlpPolicy", env, n_steps=64, use_sde=True).policy) is None
    assert numpy_policy(PPO("MlpPolicy", env, n_steps=64, policy_kwargs={
        "features_extractor_class": Doubled}).policy) is None
    assert numpy_policy(PPO("MlpPolicy", env, n_steps=64, policy_kwargs={
        "activation_fn": torch.nn.ELU}).policy) is None
    assert numpy_policy(SAC("MlpPolicy", env).policy) is None
    discrete = gymnasium.make("CartPole-v1")
    assert numpy_policy(PPO("MlpPolicy", discrete, n_steps=64).policy) is None


def _bits_equal(a: np.ndarray, b: np.ndarray) -> bool:
    """The same float32 bits (zeros' signs included), NaNs wherever the other has them."""
    nan_a, nan_b = np.isnan(a), np.isnan(b)
    return (a.shape == b.shape and a.dtype == b.dtype and np.array_equal(nan_a, nan_b)
            and np.array_equal(a.view(np.uint32)[~nan_a], b.view(np.uint32)[~nan_b]))


def test_the_compiled_ego_features_give_numpys_bits() -> None:
    # what a match process computes (EgoRows) is ego_features' numpy arithmetic to the bit,
    # on random rows and on rows full of zeros of both signs, tiny and huge values,
    # infinities and NaNs (every operation's rounding and special case)
    from agents.ego_features import EgoRows

    policy = _policy(features="ego", activation="relu")
    extractor = policy.features_extractor
    args = (extractor.half_length, extractor._own, extractor._x, extractor._y)
    scale = extractor.scale.numpy()
    rows = EgoRows(scale, *args)
    fast = numpy_policy(policy)
    specials = np.array([0.0, -0.0, 1e-30, -1e-30, 1e30, -1e30, np.inf, -np.inf, np.nan,
                         1.0, -1.0, 0.5], np.float32)
    rng = np.random.default_rng(11)
    with np.errstate(all="ignore"):
        for trial in range(300):
            extra = 6 if trial % 5 == 0 else 0  # a residual's rows: the prior's proposal after
            obs = rng.uniform(-1.5, 1.5, (int(rng.integers(1, 9)), OBS_SIZE + extra)
                              ).astype(np.float32)
            if trial % 2:
                mask = rng.random(obs.shape) < 0.25
                obs[mask] = rng.choice(specials, int(mask.sum()))
            expected = ego_features(obs, scale, *args, NUMPY)
            assert _bits_equal(rows(obs), expected), trial
            if not extra:  # the policy's own rows are observations alone
                assert _bits_equal(fast.features(obs), expected), trial
    with pytest.raises(ValueError, match="at least"):
        rows(np.zeros((2, 5), np.float32))
    with pytest.raises(ValueError, match="7 own indices"):
        EgoRows(scale, extractor.half_length, extractor._own[:3], extractor._x, extractor._y)


@pytest.mark.parametrize("size", range(1, 11))
def test_the_compiled_draw_and_score_give_numpys_bits(size: int) -> None:
    # the actions and their log-probabilities as the array arithmetic gives them, bit for
    # bit: in one compiled call below eight action dimensions (numpy sums fewer terms one
    # after another), through numpy itself from eight on (its pairwise order)
    from agents.numpy_policy import _LOG_SQRT_2PI, NumpyPolicy

    rng = np.random.default_rng(size)
    for trial in range(40):
        rows = int(rng.integers(1, 9))
        mean = (rng.standard_normal((rows, size)) * 10.0 ** rng.uniform(-3, 3)
                ).astype(np.float32)
        log_std = rng.uniform(-4.0, 1.0, size).astype(np.float32)
        policy = NumpyPolicy(lambda obs: obs, [], [], log_std)
        actions, values, log_probs = policy.step(mean, np.random.default_rng(trial))
        noise = np.random.default_rng(trial).standard_normal(mean.shape, dtype=np.float32)
        std = np.exp(log_std).astype(np.float32)
        expected = mean + std * noise
        deviation = expected - mean
        inv_two_var = (0.5 / (std.astype(np.float64) ** 2)).astype(np.float32)
        norm = np.float32(float(np.sum(log_std)) + _LOG_SQRT_2PI * size)
        expected_lp = -(deviation * deviation * inv_two_var).sum(axis=-1) - norm
        assert _bits_equal(actions, expected) and _bits_equal(log_probs, expected_lp)
        assert np.array_equal(values, mean.reshape(-1))  # no critic layers: the rows
