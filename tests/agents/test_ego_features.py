"""EgoFeatures: the robot-centred features a pure policy's network reads, from the observation
alone, as a team server's numbers say (offsets turned into the robot's frame, distances)."""

import math

import numpy as np
import pytest

pytest.importorskip("torch", reason="needs the train extra (torch)")
pytest.importorskip("stable_baselines3", reason="needs the train extra (stable_baselines3)")
import gymnasium  # noqa: E402
import torch  # noqa: E402

from agents.ego_features import EGO_SIZE, OBJECTS, EgoFeatures  # noqa: E402
from agents.residual import ObservationScaler  # noqa: E402
from teamserver.observation import OBS_INDEX, OBS_SIZE  # noqa: E402
from ubot_env.params import FieldParams  # noqa: E402

FIELD = FieldParams()
SCALER = ObservationScaler(FIELD)


def features_of(raw: np.ndarray) -> np.ndarray:
    space = gymnasium.spaces.Box(-np.inf, np.inf, (OBS_SIZE,), np.float32)
    extractor = EgoFeatures(space, [float(v) for v in SCALER.scale], FIELD.half_length)
    with torch.no_grad():
        out = extractor(torch.as_tensor(SCALER(raw))[None])[0].numpy()
    assert out.shape == (OBS_SIZE + EGO_SIZE,) == (extractor.features_dim,)
    np.testing.assert_allclose(out[:OBS_SIZE], SCALER(raw))  # the observation goes through
    return out[OBS_SIZE:]


def observation(**values: float) -> np.ndarray:
    raw = np.zeros(OBS_SIZE, np.float32)
    raw[OBS_INDEX["self_status_cos"]] = 1.0
    for name, value in values.items():
        raw[OBS_INDEX[name]] = value
    return raw


def block(features: np.ndarray, name: str) -> np.ndarray:
    k = OBJECTS.index(name) * 5
    return features[k:k + 5]


def test_offsets_turn_into_the_robots_frame() -> None:
    # The robot at (1, 0.5) faces +y (90°); the ball 1 m further along +y is straight ahead.
    raw = observation(self_status_x=1.0, self_status_y=0.5, self_status_cos=0.0,
                      self_status_sin=1.0, ball_x=1.0, ball_y=1.5)
    ball = block(features_of(raw), "ball") * 3.0  # LENGTH_SCALE
    np.testing.assert_allclose(ball, [0.0, 1.0, 1.0, 0.0, 1.0], atol=1e-5)
    # the opponent goal's centre (half_length, 0) from there: ahead-right of the robot
    goal = block(features_of(raw), "goal_for") * 3.0
    dx, dy = FIELD.half_length - 1.0, -0.5
    np.testing.assert_allclose(goal, [dx, dy, dy, -dx, math.hypot(dx, dy)], atol=1e-5)


def test_the_ball_is_rolled_on_by_its_age_at_most_a_second() -> None:
    young = observation(ball_x=0.0, ball_vx=1.0, ball_age=0.2)
    old = observation(ball_x=0.0, ball_vx=1.0, ball_age=3.0)
    assert block(features_of(young), "ball")[0] * 3.0 == pytest.approx(0.2, abs=1e-5)
    assert block(features_of(old), "ball")[0] * 3.0 == pytest.approx(1.0, abs=1e-5)


def test_ball_to_goal_direction_and_distances() -> None:
    raw = observation(ball_x=0.0, ball_y=0.0, mate_status_x=-1.0, mate_status_y=0.0)
    f = features_of(raw)
    tail = f[len(OBJECTS) * 5:]
    np.testing.assert_allclose(tail[:4], [1.0, 0.0, 1.0, 0.0], atol=1e-5)  # along +x
    np.testing.assert_allclose(tail[4:7] * 3.0, [FIELD.half_length, FIELD.half_length, 1.0],
                               atol=1e-4)


def test_the_extractor_rejects_scales_of_the_wrong_length() -> None:
    space = gymnasium.spaces.Box(-1, 1, (OBS_SIZE,), np.float32)
    with pytest.raises(ValueError, match="scales"):
        EgoFeatures(space, [1.0] * 3, FIELD.half_length)
