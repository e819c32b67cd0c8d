"""Robot-centred features for a pure policy network: what is where, seen from the robot.

A team server's observation (``teamserver.observation``) is in the team frame: the ball,
the mate, the opponents and the robot itself each at field coordinates. What a robot has to
do (drive behind the ball, face along the shot line, meet the ball with its mouth) is a
function of *differences* of those positions, and of those differences turned into the
robot's own frame. An MLP can learn subtractions, but turning a vector by the robot's
heading is a product of inputs, which a small tanh network fits poorly; the baseline's
targets are sharp functions of exactly these quantities. :class:`EgoFeatures` computes
them in the network's first (fixed, parameter-free) layer, from the scaled observation
alone, and passes them on with the observation itself:

* for the ball (rolled on by its age, as far as 1 s), the mate, both opponents and both
  goal centres: the offset from this robot in the team frame, the same offset in the
  robot's frame, and the distance;
* the unit vector from the ball to the opponent goal's centre, in both frames, and the
  ball's distance to it and to the own goal; the mate's distance to the ball;
* the ball's velocity in the robot's frame.

It is part of the policy (its class and the observation's scales are stored in the policy
file by SB3), so training and play compute the same thing, and it reads nothing a team
server does not see.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
import torch
from numba import njit
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from teamserver.observation import OBS_INDEX, OBS_SIZE, clip_ufunc

LENGTH_SCALE = 3.0  # m; offsets are divided by this (about the field's half length)
BALL_ROLL_CAP_S = 1.0  # s; the ball is rolled on along its velocity by its age, at most this
VELOCITY_SCALE = 3.0  # m/s; the ball's velocity in the robot's frame is divided by this
OBJECTS = ("ball", "mate", "opp0", "opp1", "goal_for", "goal_against")
OBSERVED = ("ball", "mate_status", "opp0_vision", "opp1_vision")  # OBJECTS' first four
EGO_SIZE = len(OBJECTS) * 5 + 4 + 3 + 2


class EgoFeatures(BaseFeaturesExtractor):
    """The scaled observation followed by :data:`EGO_SIZE` robot-centred features.

    Args:
        observation_space: the policy's (scaled) observation space; its first
            ``OBS_SIZE`` entries are the team server's observation, scaled.
        scale: the observation's scale per entry (``ObservationScaler.scale``), so the
            features can be computed in metres.
        half_length: the field's half length (m): where the goal centres are.
    """

    def __init__(self, observation_space: gymnasium.spaces.Box, scale: Sequence[float],
                 half_length: float) -> None:
        n_in = int(observation_space.shape[0])
        super().__init__(observation_space, features_dim=n_in + EGO_SIZE)
        if len(scale) != OBS_SIZE:
            raise ValueError(f"EgoFeatures needs {OBS_SIZE} scales (got {len(scale)})")
        self.register_buffer("scale", torch.as_tensor(list(scale), dtype=torch.float32))
        self.half_length = float(half_length)
        # Where the observed objects' coordinates are, in OBJECTS' order (the goals are
        # added in forward); one gather for all (not a buffer: the policy file has none).
        self._x = [OBS_INDEX[f"{name}_x"] for name in OBSERVED]
        self._y = [OBS_INDEX[f"{name}_y"] for name in OBSERVED]
        self._own = [OBS_INDEX[name] for name in (
            "self_status_x", "self_status_y", "self_status_cos", "self_status_sin",
            "ball_age", "ball_vx", "ball_vy")]

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return ego_features(observations, self.scale, self.half_length, self._own, self._x,
                            self._y, TORCH)


class ArrayOps:
    """The few whole-array operations :func:`ego_features` needs beyond arithmetic and
    indexing, for one array library (:data:`TORCH`, :data:`NUMPY`), along the last axis."""

    def __init__(self, cat, stack, sqrt, clip, zeros_like) -> None:  # noqa: ANN001
        self.cat, self.stack, self.sqrt, self.clip = cat, stack, sqrt, clip
        self.zeros_like = zeros_like


TORCH = ArrayOps(cat=lambda parts: torch.cat(parts, dim=-1),
                 stack=lambda parts: torch.stack(parts, dim=-1), sqrt=torch.sqrt,
                 clip=torch.clamp, zeros_like=torch.zeros_like)
# For the few rows a rollout step has, what the ops cost is numpy's Python-level wrappers:
# np.stack (5.3 µs) is a concatenation of new axes (3.0 µs) and np.clip (3.3 µs) the clip
# ufunc (0.8 µs), the same arrays either way.
NUMPY = ArrayOps(cat=lambda parts: np.concatenate(parts, axis=-1),
                 stack=lambda parts: np.concatenate([p[..., None] for p in parts], axis=-1),
                 sqrt=np.sqrt, clip=clip_ufunc, zeros_like=np.zeros_like)


def ego_features(observations: Any, scale: Any, half_length: float, own: list[int],
                 x: list[int], y: list[int], ops: ArrayOps) -> Any:
    """:class:`EgoFeatures`' output for ``observations`` (rows of the scaled observation),
    in the array library of ``ops``: torch for the network, numpy where a match process
    plays the policy (``agents.numpy_policy``). The two agree to the bit but for the
    square roots, which torch's CPU kernel rounds to within a few ULPs, not exactly as
    numpy does (about 17 % of random float32s differ in the last bit). ``own``, ``x``,
    ``y``: where the robot's own entries and the observed objects' coordinates are
    (``EgoFeatures``)."""
    # A few whole-array operations, not one per object: a rollout step calls this for a
    # handful of rows, where each call's overhead is what it costs.
    o = observations[..., :OBS_SIZE] * scale  # SI units again
    mine = o[..., own]
    mx, my, c, s, age, bvx, bvy = (mine[..., k:k + 1] for k in range(7))  # each (..., 1)
    age = ops.clip(age, 0.0, BALL_ROLL_CAP_S)
    xs, ys = o[..., x], o[..., y]  # ball (not rolled yet), mate, opponents
    ball_x, ball_y = xs[..., :1] + bvx * age, ys[..., :1] + bvy * age
    zeros = ops.zeros_like(mx)
    px = ops.cat([ball_x, xs[..., 1:], zeros + half_length, zeros - half_length])
    py = ops.cat([ball_y, ys[..., 1:], zeros, zeros])

    def turned(dx: Any, dy: Any) -> tuple[Any, Any]:
        return c * dx + s * dy, -s * dx + c * dy  # into the robot's frame

    dx, dy = px - mx, py - my
    fx, fy = turned(dx, dy)
    dist = ops.sqrt(dx * dx + dy * dy + 1e-9)
    # per object: dx, dy, fx, fy, dist (OBJECTS' order)
    objects = ops.stack([dx, dy, fx, fy, dist]) / LENGTH_SCALE
    gx, gy = half_length - ball_x, -ball_y
    to_goal = ops.sqrt(gx * gx + gy * gy + 1e-9)
    ux, uy = gx / to_goal, gy / to_goal
    ufx, ufy = turned(ux, uy)
    own_x, own_y = ball_x + half_length, ball_y
    mate_x, mate_y = ball_x - px[..., 1:2], ball_y - py[..., 1:2]
    vx, vy = turned(bvx, bvy)
    rest = ops.cat([
        ux, uy, ufx, ufy,
        to_goal / LENGTH_SCALE, ops.sqrt(own_x * own_x + own_y * own_y) / LENGTH_SCALE,
        ops.sqrt(mate_x * mate_x + mate_y * mate_y + 1e-9) / LENGTH_SCALE,
        vx / VELOCITY_SCALE, vy / VELOCITY_SCALE])
    return ops.cat([observations, objects.reshape(*objects.shape[:-2], -1), rest])


# --- the numpy form, compiled ------------------------------------------------------------
# A match process computes the features for a handful of rows at every decision
# (agents.numpy_policy), where ego_features' ~80 numpy calls cost ~50 µs a step for their
# overhead alone. The kernel below is the same arithmetic, row by row in float32, in the
# same order of operations: it gives ego_features(..., NUMPY)'s bits (a test holds the two
# equal, bit for bit, on random, extreme and special rows). Any change to the features goes
# into ego_features first, then here.
_F32 = np.float32
_LENGTH = _F32(LENGTH_SCALE)  # divided by, as ego_features does (not times a reciprocal)
_CAP = _F32(BALL_ROLL_CAP_S)
_TINY = _F32(1e-9)  # float32(1e-9), as numpy rounds the Python float against float32 rows
_ZERO = _F32(0.0)
_VELOCITY = _F32(VELOCITY_SCALE)


@njit(cache=True)
def _ego_rows(obs, scale, half, own, xs, ys, out):  # pragma: no cover - compiled by numba
    """``out[r] = ego_features(obs[r], ...)`` for each row ``r`` of float32 ``obs``; ``half``
    is the field's half length as float32, ``own``, ``xs``, ``ys`` int64 index arrays
    (``xs``, ``ys``: OBSERVED's, in its order: the ball first, then the mate)."""
    n_in = obs.shape[1]
    n_objects = xs.shape[0] + 2  # OBJECTS: the observed ones, then the two goal centres
    px = np.empty(n_objects, np.float32)
    py = np.empty(n_objects, np.float32)
    for r in range(obs.shape[0]):
        for j in range(n_in):
            out[r, j] = obs[r, j]
        mx = obs[r, own[0]] * scale[own[0]]
        my = obs[r, own[1]] * scale[own[1]]
        c = obs[r, own[2]] * scale[own[2]]
        s = obs[r, own[3]] * scale[own[3]]
        age = obs[r, own[4]] * scale[own[4]]
        bvx = obs[r, own[5]] * scale[own[5]]
        bvy = obs[r, own[6]] * scale[own[6]]
        if age < _ZERO:  # numpy's clip: a NaN stays, -0.0 stays
            age = _ZERO
        elif age > _CAP:
            age = _CAP
        for k in range(xs.shape[0]):
            px[k] = obs[r, xs[k]] * scale[xs[k]]
            py[k] = obs[r, ys[k]] * scale[ys[k]]
        ball_x = px[0] + bvx * age
        ball_y = py[0] + bvy * age
        px[0], py[0] = ball_x, ball_y
        px[n_objects - 2], py[n_objects - 2] = _ZERO + half, _ZERO
        px[n_objects - 1], py[n_objects - 1] = _ZERO - half, _ZERO
        j = n_in
        for k in range(n_objects):
            dx = px[k] - mx
            dy = py[k] - my
            out[r, j] = dx / _LENGTH
            out[r, j + 1] = dy / _LENGTH
            out[r, j + 2] = (c * dx + s * dy) / _LENGTH
            out[r, j + 3] = (-s * dx + c * dy) / _LENGTH
            out[r, j + 4] = np.sqrt(dx * dx + dy * dy + _TINY) / _LENGTH
            j += 5
        gx = half - ball_x
        gy = -ball_y
        to_goal = np.sqrt(gx * gx + gy * gy + _TINY)
        ux = gx / to_goal
        uy = gy / to_goal
        own_x = ball_x + half
        own_y = ball_y
        mate_x = ball_x - px[1]
        mate_y = ball_y - py[1]
        out[r, j] = ux
        out[r, j + 1] = uy
        out[r, j + 2] = c * ux + s * uy
        out[r, j + 3] = -s * ux + c * uy
        out[r, j + 4] = to_goal / _LENGTH
        out[r, j + 5] = np.sqrt(own_x * own_x + own_y * own_y) / _LENGTH
        out[r, j + 6] = np.sqrt(mate_x * mate_x + mate_y * mate_y + _TINY) / _LENGTH
        out[r, j + 7] = (c * bvx + s * bvy) / _VELOCITY
        out[r, j + 8] = (-s * bvx + c * bvy) / _VELOCITY


class EgoRows:
    """``ego_features(obs, scale, half_length, own, x, y, NUMPY)`` for 2-D float32 rows,
    through the compiled kernel: the same bits, for a rollout step's few rows at a
    fraction of the cost (``agents.numpy_policy``)."""

    def __init__(self, scale: Any, half_length: float, own: list[int], x: list[int],
                 y: list[int]) -> None:
        self.scale = np.ascontiguousarray(scale, np.float32)
        self.half = np.float32(half_length)
        self.own = np.asarray(own, np.int64)
        self.x, self.y = np.asarray(x, np.int64), np.asarray(y, np.int64)
        observed = (len(OBSERVED),)
        if self.own.shape != (7,) or self.x.shape != observed or self.y.shape != observed:
            raise ValueError(f"EgoRows needs 7 own indices and {len(OBSERVED)} x and y "
                             f"indices, one per observed object ({', '.join(OBSERVED)}) "
                             f"(got {self.own.shape}, {self.x.shape}, {self.y.shape})")

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.ascontiguousarray(obs, np.float32)
        if obs.ndim != 2 or obs.shape[1] < self.scale.shape[0]:
            raise ValueError(f"EgoRows needs rows of at least {self.scale.shape[0]} entries "
                             f"(got shape {obs.shape})")
        out = np.empty((obs.shape[0], obs.shape[1] + EGO_SIZE), np.float32)
        _ego_rows(obs, self.scale, self.half, self.own, self.x, self.y, out)
        return out


__all__ = ["EgoFeatures", "EGO_SIZE", "ego_features", "ArrayOps", "TORCH", "NUMPY",
           "EgoRows", "VELOCITY_SCALE"]
