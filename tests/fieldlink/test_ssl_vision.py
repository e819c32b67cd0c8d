"""SSL-Vision messages <-> our frames and field: SI at the boundary, ids, geometry."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fieldlink import ssl_vision_wrapper_pb2 as pb
from fieldlink.ssl_vision import (
    TopCamera,
    VisionIds,
    VisionPacketError,
    decode,
    detection_packet,
    frame_from_detection,
    geometry_from_packet,
    geometry_packet,
)
from teamserver.field import FieldLayout
from ubot_env.params import FieldParams
from ubot_env.vision import VisionFrame

FRAME = VisionFrame(41, 1000, 1035, ((1.25, -0.5, 3.0), None, (-2.0, 1.5, -1.0), (0.0, 0.0, 0.0)),
                    (0.3, -0.25))


def _wire(frame=FRAME, ids=None, t_capture=100.0, t_sent=100.035):
    ids = ids if ids is not None else VisionIds()
    return decode(detection_packet(frame, ids, t_capture, t_sent).SerializeToString())


def test_detection_is_in_mm_and_radians_by_colour_and_id() -> None:
    det = _wire().detection
    assert det.frame_number == 41 and det.camera_id == 0
    assert det.t_capture == 100.0 and det.t_sent == 100.035
    blue = {r.robot_id: r for r in det.robots_blue}
    yellow = {r.robot_id: r for r in det.robots_yellow}
    assert set(blue) == {0} and set(yellow) == {0, 1}  # blue 1 was not seen
    assert (blue[0].x, blue[0].y) == (1250.0, -500.0)
    assert blue[0].orientation == pytest.approx(3.0, abs=1e-6)
    assert (yellow[0].x, yellow[0].y) == (-2000.0, 1500.0)
    assert yellow[0].height == pytest.approx(150.0)
    assert [(b.x, b.y) for b in det.balls] == [(300.0, -250.0)]
    # pixels of the camera above the centre: the centre is the image's centre
    assert (yellow[1].pixel_x, yellow[1].pixel_y) == (390.0, 290.0)


def test_round_trip_gives_the_frame_back_on_the_receivers_clock() -> None:
    frame = frame_from_detection(_wire().detection, VisionIds(), receive_ms=5000)
    assert frame.frame_number == 41
    assert (frame.capture_ms, frame.arrival_ms) == (4965, 5000)  # 35 ms before it arrived
    assert frame.robots[1] is None
    for got, want in zip(frame.robots, FRAME.robots, strict=True):
        if want is not None:
            assert got == pytest.approx(want, abs=1e-6)
    assert frame.ball == pytest.approx(FRAME.ball)


def test_ids_pick_the_robots_and_unknown_ones_are_ignored() -> None:
    ids = VisionIds((("yellow", 7), ("blue", 3)))
    frame = VisionFrame(1, 0, 0, ((1.0, 2.0, 0.5), (-1.0, 0.0, 0.0)), None)
    det = _wire(frame, ids).detection
    assert [r.robot_id for r in det.robots_yellow] == [7]
    assert [r.robot_id for r in det.robots_blue] == [3]
    back = frame_from_detection(det, VisionIds((("blue", 3),)), 0)
    assert back.robots == ((-1.0, 0.0, 0.0),) and back.ball is None


def test_the_most_confident_detection_counts_and_missing_orientation_does_not() -> None:
    packet = pb.SSL_WrapperPacket()
    det = packet.detection
    det.frame_number, det.t_capture, det.t_sent, det.camera_id = 3, 1.0, 1.0, 1
    det.robots_blue.add(confidence=0.5, robot_id=0, x=100, y=0, orientation=0.0,
                        pixel_x=0, pixel_y=0)
    det.robots_blue.add(confidence=0.9, robot_id=0, x=200, y=0, orientation=1.0,
                        pixel_x=0, pixel_y=0)
    det.robots_blue.add(confidence=1.0, robot_id=1, x=300, y=0, pixel_x=0, pixel_y=0)
    det.balls.add(confidence=0.2, x=10, y=0, pixel_x=0, pixel_y=0)
    det.balls.add(confidence=0.8, x=20, y=0, pixel_x=0, pixel_y=0)
    frame = frame_from_detection(decode(packet.SerializeToString()).detection, VisionIds(), 0)
    assert frame.robots[0] == pytest.approx((0.2, 0.0, 1.0))
    assert frame.robots[1] is None  # no orientation: no use to a robot's fusion
    assert frame.ball == pytest.approx((0.02, 0.0))
    picky = frame_from_detection(det, VisionIds(), 0, min_confidence=0.95)
    assert picky.robots[0] is None and picky.ball is None


def test_turned_field_turns_poses_by_pi() -> None:
    frame = frame_from_detection(_wire().detection, VisionIds(), 0, turned=True)
    x, y, theta = frame.robots[0]
    assert (x, y) == pytest.approx((-1.25, 0.5))
    assert math.remainder(theta - (3.0 + math.pi), 2 * math.pi) == pytest.approx(0.0, abs=1e-6)
    assert frame.ball == pytest.approx((-0.3, 0.25))


@given(st.floats(-9.0, 9.0), st.floats(-9.0, 9.0), st.floats(-10.0, 10.0))
def test_any_pose_survives_the_wire_to_float32_precision(x, y, theta) -> None:
    frame = VisionFrame(1, 0, 0, ((x, y, theta),), (y, x))
    back = frame_from_detection(_wire(frame, VisionIds((("blue", 0),))).detection,
                                VisionIds((("blue", 0),)), 0)
    bx, by, bt = back.robots[0]
    assert (bx, by) == pytest.approx((x, y), abs=1e-6)  # float32 mm: < 1 µm at 9 m
    assert abs(math.remainder(bt - theta, 2 * math.pi)) < 1e-6
    assert back.ball == pytest.approx((y, x), abs=1e-6)


def test_geometry_round_trip_in_si() -> None:
    field = FieldParams()
    geometry = geometry_from_packet(decode(geometry_packet(field).SerializeToString()).geometry)
    assert (geometry.length, geometry.width) == (6.05, 4.05)
    assert (geometry.goal_width, geometry.goal_depth, geometry.boundary_width) == (0.7, 0.18, 0.25)
    names = {line.name: line for line in geometry.lines}
    assert {"TopTouchLine", "BottomTouchLine", "LeftGoalLine", "RightGoalLine",
            "HalfwayLine", "CenterLine"} <= set(names)
    assert names["RightGoalLine"].p1 == pytest.approx((3.025, -2.025))
    assert names["TopTouchLine"].thickness == pytest.approx(0.01)
    (circle,) = geometry.arcs
    assert circle.name == "CenterCircle" and circle.radius == pytest.approx(0.5)
    assert geometry.camera_ids == (0,) and geometry.camera_heights == (pytest.approx(4.0),)
    assert geometry.field_params() == FieldLayout(length=field.length, width=field.width)
    assert geometry.field_params(field) == field  # a simulated field keeps its walls


def test_geometry_of_another_field() -> None:
    import dataclasses

    field = dataclasses.replace(FieldParams(), length=9.0, width=6.0, goal_width=1.0)
    back = geometry_from_packet(geometry_packet(field, TopCamera(camera_id=3)).geometry)
    assert (back.length, back.width, back.goal_width) == (9.0, 6.0, 1.0)
    assert back.camera_ids == (3,)
    assert back.field_params().half_length == 4.5


@pytest.mark.parametrize("data", [b"\xff\xff\xff", b"\x0a\x02\x08\x01"])  # junk; no t_capture
def test_a_bad_datagram_raises_vision_packet_error(data) -> None:
    with pytest.raises(VisionPacketError):
        decode(data)


def test_vision_ids_parse_and_refuse_nonsense() -> None:
    assert VisionIds.parse("blue:0, yellow:12").robots == (("blue", 0), ("yellow", 12))
    for bad in ("red:0", "blue:16", "blue:x", "blue:0,blue:0"):
        with pytest.raises(ValueError):
            VisionIds.parse(bad)
