"""An SB3 actor-critic policy's rollout step in numpy: what a match process plays.

During a rollout (``agents.worker_rollouts``) each match process computes, every 100 ms
decision, the actions of its robots, the critic's values and the actions' log-probabilities
for a handful of rows. Through torch and SB3's distribution objects that is about a hundred
library calls of a few microseconds each: 0.6 ms a decision on this machine, half of a
match step (docs/performance.md). The same arithmetic in numpy on the policy's weights
costs a fraction of that (a step of four rows, two matches' robots, ~70 µs), its
elementwise parts in two compiled (numba) calls that give numpy's bits: the features and
the Gaussian draw with its log-probabilities. :func:`numpy_policy` reads the weights of an SB3
``ActorCriticPolicy`` made of the parts this project trains with:

* the features: SB3's ``FlattenExtractor`` (the observation as it is) or
  ``agents.ego_features.EgoFeatures`` (the same function's numpy arithmetic, compiled:
  ``EgoRows``, its bits);
* the actor's and the critic's ``Linear`` layers with ReLU or tanh between them
  (``MlpExtractor``), shared features;
* a diagonal Gaussian with state-independent log σ (``DiagGaussianDistribution``).

Any other policy (another extractor, gSDE, squashed or discrete actions, separate
extractors) gets ``None``, and the caller plays it through torch. The results agree with
torch's to float32's last bits, not to the bit: the linear layers' sums run in another
BLAS's order, and torch's square roots are not rounded exactly (``ego_features``); the
tests hold the values and log-probabilities to the torch policy's within 1e-5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


@dataclass(frozen=True)
class _Layer:
    weight_t: np.ndarray  # (in, out) float32: x @ weight_t + bias
    bias: np.ndarray
    activation: Any  # None, np.tanh, or _relu


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0, out=x)


class NumpyPolicy:
    """The rollout step of an SB3 actor-critic policy, in numpy (module docstring)."""

    def __init__(self, features: Any, actor: list[_Layer], critic: list[_Layer],
                 log_std: np.ndarray) -> None:
        self._features = features
        self._actor, self._critic = actor, critic
        self._std = np.exp(log_std).astype(np.float32)
        self._log_std_sum = float(np.sum(log_std.astype(np.float32)))
        self._inv_two_var = (0.5 / (self._std.astype(np.float64) ** 2)).astype(np.float32)

    @staticmethod
    def _run(layers: list[_Layer], x: np.ndarray) -> np.ndarray:
        for layer in layers:
            x = x @ layer.weight_t
            x += layer.bias
            if layer.activation is not None:
                x = layer.activation(x)
        return x

    def features(self, obs: np.ndarray) -> np.ndarray:
        """The features extractor's output for rows ``obs`` (float32)."""
        return self._features(np.asarray(obs, np.float32))

    def values(self, obs: np.ndarray) -> np.ndarray:
        """The critic's value of each row of ``obs``, shape (rows,)."""
        return self._run(self._critic, self.features(obs)).reshape(-1)

    def step(self, obs: np.ndarray, rng: np.random.Generator
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Actions drawn for rows ``obs`` (from ``rng``), the critic's values and the actions'
        log-probabilities: what ``policy(obs)`` gives in torch, as float32 arrays."""
        features = self.features(obs)
        mean = self._run(self._actor, features)
        noise = rng.standard_normal(mean.shape, dtype=np.float32)
        norm = np.float32(self._log_std_sum + _LOG_SQRT_2PI * mean.shape[-1])
        if mean.shape[-1] < _PAIRWISE:
            actions = np.empty_like(mean)
            log_probs = np.empty(mean.shape[0], np.float32)
            _draw_and_score(mean, self._std, noise, self._inv_two_var, norm, actions,
                            log_probs)
        else:  # numpy sums eight or more terms pairwise: its own order, through it
            actions = mean + self._std * noise
            deviation = actions - mean
            log_probs = -(deviation * deviation * self._inv_two_var).sum(axis=-1) - norm
        return actions, self._run(self._critic, features).reshape(-1), log_probs


# numpy's float sums add fewer than this many terms one after the other, from 0; from eight
# on it keeps eight partial sums (its pairwise summation), another order
_PAIRWISE = 8


@njit(cache=True)
def _draw_and_score(mean, std, noise, inv_two_var, norm, actions, log_probs):  # pragma: no cover
    """``actions = mean + std · noise`` and each row's log N(a; μ, σ) summed over the
    action's dimensions, as SB3's ``Normal.log_prob`` sums it: ``−Σ (a − μ)² / 2σ² −
    norm``, in float32 and in numpy's order (``a − μ`` from the rounded action, the sum
    from 0 and the first dimension on, as numpy sums fewer than ``_PAIRWISE`` terms), so
    the same bits as those array operations give (a test holds them equal) in one call
    instead of eight."""
    for r in range(mean.shape[0]):
        total = np.float32(0.0)
        for k in range(mean.shape[1]):
            a = mean[r, k] + std[k] * noise[r, k]
            actions[r, k] = a
            d = a - mean[r, k]
            total += d * d * inv_two_var[k]
        log_probs[r] = -total - norm


def _layers(sequential: Any, head: Any) -> list[_Layer] | None:
    """The ``Linear`` layers of an ``MlpExtractor`` branch and its head, with their
    activations; ``None`` for any other module."""
    import torch

    layers: list[_Layer] = []
    for module in [*sequential, head]:
        if isinstance(module, torch.nn.Linear):
            layers.append(_Layer(module.weight.detach().numpy().T.astype(np.float32).copy(),
                                 module.bias.detach().numpy().astype(np.float32).copy(), None))
        elif isinstance(module, (torch.nn.ReLU, torch.nn.Tanh)) and layers \
                and layers[-1].activation is None:
            activation = _relu if isinstance(module, torch.nn.ReLU) else np.tanh
            layers[-1] = _Layer(layers[-1].weight_t, layers[-1].bias, activation)
        else:
            return None
    return layers


def _features(extractor: Any) -> Any:
    """A numpy function for an SB3 features extractor this module knows, else ``None``."""
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if type(extractor) is FlattenExtractor:
        return lambda obs: obs.reshape(obs.shape[0], -1)
    from agents.ego_features import EgoFeatures, EgoRows

    if type(extractor) is EgoFeatures:  # ego_features' numpy arithmetic, compiled
        return EgoRows(extractor.scale.detach().numpy(), extractor.half_length,
                       extractor._own, extractor._x, extractor._y)
    return None


def numpy_policy(policy: Any) -> NumpyPolicy | None:
    """The :class:`NumpyPolicy` of an SB3 ``ActorCriticPolicy`` built from the parts in the
    module docstring, its weights as they are now; ``None`` for any other policy."""
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy

    if not isinstance(policy, ActorCriticPolicy) or policy.use_sde or policy.squash_output \
            or not policy.share_features_extractor \
            or type(policy.action_dist) is not DiagGaussianDistribution:
        return None
    features = _features(policy.features_extractor)
    extractor = policy.mlp_extractor
    actor = _layers(extractor.policy_net, policy.action_net)
    critic = _layers(extractor.value_net, policy.value_net)
    if features is None or actor is None or critic is None:
        return None
    log_std = policy.log_std.detach().numpy().astype(np.float32).copy()
    return NumpyPolicy(features, actor, critic, log_std)


__all__ = ["NumpyPolicy", "numpy_policy"]
