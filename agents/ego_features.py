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

import gymnasium
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from teamserver.observation import OBS_INDEX, OBS_SIZE

LENGTH_SCALE = 3.0  # m; offsets are divided by this (about the field's half length)
BALL_ROLL_CAP_S = 1.0  # s; the ball is rolled on along its velocity by its age, at most this
OBJECTS = ("ball", "mate", "opp0", "opp1", "goal_for", "goal_against")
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

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        o = observations[..., :OBS_SIZE] * self.scale  # SI units again

        def col(name: str) -> torch.Tensor:
            return o[..., OBS_INDEX[name]]

        mx, my = col("self_status_x"), col("self_status_y")
        c, s = col("self_status_cos"), col("self_status_sin")
        age = torch.clamp(col("ball_age"), 0.0, BALL_ROLL_CAP_S)
        bvx, bvy = col("ball_vx"), col("ball_vy")
        ball = (col("ball_x") + bvx * age, col("ball_y") + bvy * age)
        zeros = torch.zeros_like(mx)
        points = {
            "ball": ball,
            "mate": (col("mate_status_x"), col("mate_status_y")),
            "opp0": (col("opp0_vision_x"), col("opp0_vision_y")),
            "opp1": (col("opp1_vision_x"), col("opp1_vision_y")),
            "goal_for": (zeros + self.half_length, zeros),
            "goal_against": (zeros - self.half_length, zeros),
        }
        out = []

        def turned(dx: torch.Tensor, dy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            return c * dx + s * dy, -s * dx + c * dy  # into the robot's frame

        for name in OBJECTS:
            px, py = points[name]
            dx, dy = px - mx, py - my
            fx, fy = turned(dx, dy)
            dist = torch.sqrt(dx * dx + dy * dy + 1e-9)
            out += [dx / LENGTH_SCALE, dy / LENGTH_SCALE, fx / LENGTH_SCALE, fy / LENGTH_SCALE,
                    dist / LENGTH_SCALE]
        gx, gy = self.half_length - ball[0], -ball[1]
        to_goal = torch.sqrt(gx * gx + gy * gy + 1e-9)
        ux, uy = gx / to_goal, gy / to_goal
        fx, fy = turned(ux, uy)
        out += [ux, uy, fx, fy]
        own_x, own_y = ball[0] + self.half_length, ball[1]
        mate_x, mate_y = ball[0] - points["mate"][0], ball[1] - points["mate"][1]
        out += [to_goal / LENGTH_SCALE, torch.sqrt(own_x * own_x + own_y * own_y) / LENGTH_SCALE,
                torch.sqrt(mate_x * mate_x + mate_y * mate_y + 1e-9) / LENGTH_SCALE]
        vx, vy = turned(bvx, bvy)
        out += [vx / 3.0, vy / 3.0]
        return torch.cat([observations, torch.stack(out, dim=-1)], dim=-1)


__all__ = ["EgoFeatures", "EGO_SIZE"]
