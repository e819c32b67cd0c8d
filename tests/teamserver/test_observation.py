"""The observation vector (layout, tracking, team frames) and the action codec."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from teamserver.observation import (
    ACTION_SIZE,
    AGE_CAP,
    OBS_INDEX,
    OBS_SIZE,
    OBSERVATION_FIELDS,
    ActionCodec,
    ObservationBuilder,
    TeamCommand,
    VisionTracker,
    decode_observation,
    observation_bounds,
    observation_table,
)
from ubot_env.params import FieldParams
from ubot_env.vision import VisionFrame

FIELD = FieldParams()


def frame(k: int, capture_ms: int, robots, ball) -> VisionFrame:
    return VisionFrame(k, capture_ms, capture_ms + 35, tuple(robots), ball)


def test_layout_names_are_unique_and_the_table_lists_each_once() -> None:
    names = [f.name for f in OBSERVATION_FIELDS]
    assert len(set(names)) == len(names) == OBS_SIZE == 49
    table = observation_table(FIELD)
    assert all(f"`{name}`" in table for name in names)
    assert len(table.splitlines()) == OBS_SIZE + 2


def test_bounds_hold_positions_within_the_walls() -> None:
    low, high = observation_bounds(FIELD)
    assert high[OBS_INDEX["ball_x"]] == pytest.approx(FIELD.wall_half_length)
    assert low[OBS_INDEX["self_vision_age"]] == 0 and high[OBS_INDEX["ball_age"]] == AGE_CAP
    assert (low < high).all()


def test_tracker_fits_the_velocity_of_a_steady_motion_and_keeps_the_newest_pose() -> None:
    tracker = VisionTracker(1)
    for k in range(6):
        t = 1000 + 33 * k
        tracker.on_frame(frame(k, t, [(0.5 + 1.2 * t / 1000, 0.1, 0.3)],
                               (-0.8 * t / 1000, 2.0 * t / 1000)))
    assert tracker.robots[0].velocity() == pytest.approx((1.2, 0.0), abs=1e-9)
    assert tracker.ball.velocity() == pytest.approx((-0.8, 2.0), abs=1e-9)
    assert tracker.robots[0].capture_ms == 1000 + 33 * 5


def test_a_missing_detection_keeps_the_last_one() -> None:
    tracker = VisionTracker(2)
    tracker.on_frame(frame(1, 100, [(1.0, 1.0, 0.0), (2.0, 2.0, 0.0)], (0.0, 0.0)))
    tracker.on_frame(frame(2, 133, [None, (2.1, 2.0, 0.0)], None))
    assert tracker.robots[0].pose == (1.0, 1.0, 0.0) and tracker.robots[0].capture_ms == 100
    assert tracker.ball.capture_ms == 100 and tracker.robots[1].capture_ms == 133


def _snapshot(poses, ball, statuses, now=500):
    tracker = VisionTracker(4)
    tracker.on_frame(frame(1, now - 40, poses, ball))
    return ObservationBuilder.snapshot(statuses, tracker, now)


def test_yellow_sees_a_turned_world_as_blue_sees_the_original() -> None:
    builder = ObservationBuilder(FIELD)
    poses = [(-1.0, 0.3, 0.2), (-2.0, -0.5, 1.0), (1.5, 0.4, 3.0), (0.5, -1.0, -2.0)]
    statuses = [((x + 0.01, y, t), k == 0, 0.02) for k, (x, y, t) in enumerate(poses)]
    turned = [(-x, -y, t + math.pi) for x, y, t in poses]
    turned_statuses = [((-p[0], -p[1], p[2] + math.pi), pos, age) for p, pos, age in statuses]
    # Swap the colours: yellow robots (2, 3) now stand where blue (0, 1) stood, turned.
    swapped = [turned[2], turned[3], turned[0], turned[1]]
    swapped_statuses = [turned_statuses[2], turned_statuses[3], turned_statuses[0],
                        turned_statuses[1]]
    blue = builder.build(1.0, 0, 1, (2, 3), _snapshot(poses, (0.2, 0.1), statuses), (1, 2), 0.5)
    yellow = builder.build(-1.0, 2, 3, (0, 1),
                           _snapshot(swapped, (-0.2, -0.1), swapped_statuses), (1, 2), 0.5)
    np.testing.assert_allclose(yellow, blue, atol=1e-6)


def test_decode_reads_back_what_build_wrote() -> None:
    builder = ObservationBuilder(FIELD)
    poses = [(-1.0, 0.3, 0.2), (-2.0, -0.5, 1.0), (1.5, 0.4, 3.0), None]
    statuses = [((-1.01, 0.3, 0.21), True, 0.03), ((-2.0, -0.5, 1.0), False, 0.01),
                (None, False, 0.0), (None, False, 0.0)]
    obs = builder.build(1.0, 0, 1, (2, 3), _snapshot(poses, None, statuses), (3, 1), 0.25)
    seen = decode_observation(obs)
    assert (seen.me.x, seen.me.y, seen.me.theta) == pytest.approx((-1.01, 0.3, 0.21), abs=1e-6)
    assert seen.me.possession and not seen.mate.possession
    assert seen.vision[2].x == pytest.approx(1.5) and seen.vision[2].age == pytest.approx(0.04)
    assert seen.vision[3].age == AGE_CAP and seen.ball.age == AGE_CAP
    assert (seen.goals_for, seen.goals_against, seen.time_left) == (3, 1, 0.25)
    with pytest.raises(ValueError, match="shape"):
        decode_observation(obs[:-1])


@given(x=st.floats(-3.0, 3.0), y=st.floats(-2.0, 2.0), theta=st.floats(-3.1, 3.1),
       kick=st.sampled_from(["none", "on_ball", "now"]), force=st.integers(1, 9),
       dribbler=st.booleans())
def test_codec_round_trips_a_command(x, y, theta, kick, force, dribbler) -> None:
    codec = ActionCodec(FIELD)
    action = codec.encode(TeamCommand(x, y, theta, kick, force, dribbler))
    assert action.shape == (ACTION_SIZE,) and action.dtype == np.float32
    back = codec.decode(action)
    assert (back.x, back.y, back.theta) == pytest.approx((x, y, theta), abs=1e-5)
    assert (back.kick, back.kick_force, back.dribbler) == (kick, force, dribbler)


def test_relative_codec_turns_an_absolute_target_into_an_offset_from_the_robot() -> None:
    codec = ActionCodec(FIELD, relative=True, reach=1.0)
    action = codec.encode_absolute(TeamCommand(1.3, -0.2, 3.0), own_pose=(1.0, 0.0, -3.0))
    back = codec.decode(action)
    assert (back.x, back.y) == pytest.approx((0.3, -0.2), abs=1e-6)
    assert back.theta == pytest.approx(6.0 - 2 * math.pi, abs=1e-6)  # the short way round


def test_codec_clips_out_of_range_actions_and_refuses_bad_commands() -> None:
    codec = ActionCodec(FIELD)
    back = codec.decode(np.array([5.0, -5.0, 0.0, 9.0, 9.0, 1.0]))
    assert (back.x, back.y, back.kick, back.kick_force) == (
        FIELD.half_length, -FIELD.half_width, "now", 9)
    with pytest.raises(ValueError, match="kick"):
        codec.encode(TeamCommand(0, 0, 0, kick="later"))
    with pytest.raises(ValueError, match="kick_force"):
        codec.encode(TeamCommand(0, 0, 0, kick_force=0))
