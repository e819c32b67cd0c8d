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
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from teamserver.observation import OBS_INDEX, OBS_SIZE, clip_ufunc

LENGTH_SCALE = 3.0  # m; offsets are divided by this (about the field's half length)
BALL_ROLL_CAP_S = 1.0  # s; the ball is rolled on along its velocity by its age, at most this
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
        vx / 3.0, vy / 3.0])
    return ops.cat([observations, objects.reshape(*objects.shape[:-2], -1), rest])


__all__ = ["EgoFeatures", "EGO_SIZE", "ego_features", "ArrayOps", "TORCH", "NUMPY"]
