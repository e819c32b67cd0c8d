"""SSL-Vision's messages to and from our vision frames and field, in SI units: pure, no I/O.

SSL-Vision (and every SSL simulator and tool) sends one ``SSL_WrapperPacket`` per UDP
datagram: a camera's detection frame, and now and then the field's geometry. The messages
are ours (``ssl_vision_wrapper.proto``, names and numbers as the protocol documents them);
mm and radians exist only inside them. Here:

- :func:`detection_packet` / :func:`frame_from_detection`: a
  ``teamserver.vision.VisionFrame`` (robot ``i`` is the ``i``-th of :class:`VisionIds`, e.g.
  blue 0, blue 1, yellow 0, yellow 1) to a detection and back.
- :func:`geometry_packet` / :func:`geometry_from_packet`: ``FieldLayout`` to the geometry
  message and back (:class:`FieldGeometry`).
- :func:`check_packet`: what a team server accepts. A datagram is dropped whole, for one of
  :data:`DROP_REASONS`, when it is not a wrapper packet, carries nothing, has a capture or
  send time that is not finite or a latency the command packet cannot carry, has a value
  that is not finite, a detection beyond the field's walls (plus :data:`OFF_FIELD_MARGIN`),
  or a geometry no field has. So every frame made from an accepted packet encodes into a
  command packet (docs/field.md, "What the team server accepts").

Time: SSL-Vision stamps a frame with its capture and send times on the vision computer's
clock (s). A team server on another computer cannot compare those with its own clock, so
it takes the frame's age on arrival as ``t_sent − t_capture`` (the vision pipeline's
latency; the network adds well under a millisecond) and places the capture that long
before it received the datagram, on its own clock.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from google.protobuf.message import DecodeError

from controllers.packet_types import MAX_AGE_MS
from fieldlink import ssl_vision_wrapper_pb2 as pb
from teamserver.field import FieldLayout
from teamserver.vision import VisionFrame

WrapperPacket = pb.SSL_WrapperPacket
COLOURS = ("blue", "yellow")
MAX_ROBOT_ID = 15  # SSL rules: robot ids 0..15 per team (the patterns on the robots' tops)
LINE_THICKNESS = 0.010  # m; SSL rules: field lines are 10 mm wide
ROBOT_HEIGHT = 0.15  # m; SSL rules' limit, sent as the detection's optional height
# m beyond the inner face of the walls a detection may lie: ours. Calibration errors at a
# camera's edge are centimetres; a robot lifted onto the wall by hand is within it.
OFF_FIELD_MARGIN = 0.5
# s; the oldest detection the command packet can carry as vision (its 3-digit ms age).
MAX_LATENCY_S = MAX_AGE_MS / 1000.0
# m; no field is longer or wider between its lines (SSL division A: 12 m x 9 m).
MAX_FIELD_SIZE = 30.0
# Why a datagram was dropped, as the receiver counts them (the serial parser's way).
DROP_REASONS = ("bad_protobuf", "empty", "non_finite_time", "bad_latency", "non_finite_value",
                "off_field", "bad_geometry")


class VisionPacketError(ValueError):
    """A datagram a team server does not accept; ``reason`` is one of :data:`DROP_REASONS`
    (``bad_protobuf``: not an SSL_WrapperPacket, or one lacking a required field)."""

    def __init__(self, message: str, reason: str = "bad_protobuf") -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class VisionIds:
    """Which SSL-Vision robot (team colour, pattern id) is robot ``i`` of a ``VisionFrame``."""

    robots: tuple[tuple[str, int], ...] = (("blue", 0), ("blue", 1), ("yellow", 0), ("yellow", 1))

    def __post_init__(self) -> None:
        for entry in self.robots:
            if (len(entry) != 2 or entry[0] not in COLOURS or isinstance(entry[1], bool)
                    or not isinstance(entry[1], int) or not 0 <= entry[1] <= MAX_ROBOT_ID):
                raise ValueError(f"VisionIds: each robot is (colour in {COLOURS}, id 0.."
                                 f"{MAX_ROBOT_ID}) (got {entry!r})")
        if len(set(self.robots)) != len(self.robots):
            raise ValueError(f"VisionIds: a robot appears twice in {self.robots}")

    @classmethod
    def parse(cls, text: str) -> VisionIds:
        """``"blue:0,blue:1,yellow:0,yellow:1"`` (a command line's form)."""
        robots = []
        for item in text.split(","):
            colour, _, number = item.strip().partition(":")
            if not number.isdigit():
                raise ValueError(f"VisionIds: expected colour:id, got {item!r}")
            robots.append((colour, int(number)))
        return cls(tuple(robots))

    def index(self) -> dict[tuple[str, int], int]:
        return {entry: i for i, entry in enumerate(self.robots)}


@dataclass(frozen=True)
class TopCamera:
    """A pinhole camera straight above the field's centre: the pixel coordinates and the
    calibration a simulated frame carries (SSL tools show them; we never use them)."""

    camera_id: int = 0
    height: float = 4.0  # m above the field; ours, a lab ceiling
    focal_length: float = 500.0  # px; ours: the 6.05 m field spans 756 px at 4 m
    image_width: int = 780  # px; SSL-Vision's common 780 x 580 cameras
    image_height: int = 580  # px

    def pixel(self, x: float, y: float) -> tuple[float, float]:
        """World (m) to image (px): the image's y runs down, the field's up."""
        scale = self.focal_length / self.height
        return self.image_width / 2 + scale * x, self.image_height / 2 - scale * y


@dataclass(frozen=True)
class FieldLine:
    name: str
    p1: tuple[float, float]  # m
    p2: tuple[float, float]  # m
    thickness: float  # m


@dataclass(frozen=True)
class FieldArc:
    name: str
    centre: tuple[float, float]  # m
    radius: float  # m
    a1: float  # rad
    a2: float  # rad
    thickness: float  # m


@dataclass(frozen=True)
class FieldGeometry:
    """An ``SSL_GeometryData`` in SI units."""

    length: float  # m, between the goal lines
    width: float  # m, between the touch lines
    goal_width: float  # m
    goal_depth: float  # m
    boundary_width: float  # m
    lines: tuple[FieldLine, ...] = ()
    arcs: tuple[FieldArc, ...] = ()
    camera_ids: tuple[int, ...] = ()
    camera_heights: tuple[float | None, ...] = ()  # m, derived_camera_world_tz if sent

    def field_params(self, base: FieldLayout | None = None) -> FieldLayout:
        """``base`` (default: SSL 2013) with the sizes vision reported."""
        base = base if base is not None else FieldLayout()
        return dataclasses.replace(base, length=self.length, width=self.width,
                                   goal_width=self.goal_width, goal_depth=self.goal_depth,
                                   boundary_width=self.boundary_width)


# --- ours -> the wire ----------------------------------------------------------------------
def _mm(metres: float) -> float:
    return metres * 1000.0


def detection_packet(frame: VisionFrame, ids: VisionIds, t_capture: float, t_sent: float,
                     camera: TopCamera = TopCamera()) -> pb.SSL_WrapperPacket:
    """One camera's detection of ``frame``; ``t_capture``/``t_sent`` in s on the sender's clock."""
    if len(frame.robots) != len(ids.robots):
        raise ValueError(f"detection_packet: frame has {len(frame.robots)} robots, VisionIds "
                         f"names {len(ids.robots)}")
    packet = pb.SSL_WrapperPacket()
    det = packet.detection
    det.frame_number = frame.frame_number
    det.t_capture = t_capture
    det.t_sent = t_sent
    det.camera_id = camera.camera_id
    if frame.ball is not None:
        x, y = frame.ball
        px, py = camera.pixel(x, y)
        det.balls.add(confidence=1.0, x=_mm(x), y=_mm(y), z=0.0, pixel_x=px, pixel_y=py)
    for (colour, number), pose in zip(ids.robots, frame.robots, strict=True):
        if pose is None:
            continue
        x, y, theta = pose
        px, py = camera.pixel(x, y)
        robots = det.robots_blue if colour == "blue" else det.robots_yellow
        robots.add(confidence=1.0, robot_id=number, x=_mm(x), y=_mm(y),
                   orientation=math.remainder(theta, 2 * math.pi), pixel_x=px, pixel_y=py,
                   height=_mm(ROBOT_HEIGHT))
    return packet


def geometry_packet(field: FieldLayout, camera: TopCamera = TopCamera()) -> pb.SSL_WrapperPacket:
    """The field's geometry (field lines named as SSL-Vision names them) and the camera."""
    packet = pb.SSL_WrapperPacket()
    size = packet.geometry.field
    size.field_length = round(_mm(field.length))
    size.field_width = round(_mm(field.width))
    size.goal_width = round(_mm(field.goal_width))
    size.goal_depth = round(_mm(field.goal_depth))
    size.boundary_width = round(_mm(field.boundary_width))
    hx, hy, t = field.half_length, field.half_width, _mm(LINE_THICKNESS)
    for name, (x1, y1), (x2, y2) in (
        ("TopTouchLine", (-hx, hy), (hx, hy)),
        ("BottomTouchLine", (-hx, -hy), (hx, -hy)),
        ("LeftGoalLine", (-hx, -hy), (-hx, hy)),
        ("RightGoalLine", (hx, -hy), (hx, hy)),
        ("HalfwayLine", (0.0, -hy), (0.0, hy)),
        ("CenterLine", (-hx, 0.0), (hx, 0.0)),
    ):
        line = size.field_lines.add(name=name, thickness=t)
        line.p1.x, line.p1.y, line.p2.x, line.p2.y = _mm(x1), _mm(y1), _mm(x2), _mm(y2)
    arc = size.field_arcs.add(name="CenterCircle", radius=_mm(field.centre_circle_radius),
                              a1=0.0, a2=2 * math.pi, thickness=t)
    arc.center.x = arc.center.y = 0.0
    packet.geometry.calib.add(
        camera_id=camera.camera_id, focal_length=camera.focal_length,
        principal_point_x=camera.image_width / 2, principal_point_y=camera.image_height / 2,
        distortion=0.0,
        # Looking straight down: the camera turned by π about the field's x axis.
        q0=1.0, q1=0.0, q2=0.0, q3=0.0,
        tx=0.0, ty=0.0, tz=_mm(camera.height),
        derived_camera_world_tx=0.0, derived_camera_world_ty=0.0,
        derived_camera_world_tz=_mm(camera.height))
    return packet


# --- the wire -> ours ----------------------------------------------------------------------
def decode(data: bytes) -> pb.SSL_WrapperPacket:
    """A datagram's bytes to a wrapper packet; raises :class:`VisionPacketError`."""
    packet = pb.SSL_WrapperPacket()
    try:
        packet.ParseFromString(data)
    except DecodeError as exc:
        raise VisionPacketError(f"not an SSL_WrapperPacket: {exc}") from None
    except Exception as exc:  # any datagram at all: whatever the parser makes of it, drop it
        raise VisionPacketError(f"not an SSL_WrapperPacket: {type(exc).__name__}: {exc}") \
            from None
    if not packet.IsInitialized():  # the parser itself lets a missing required field pass
        raise VisionPacketError("SSL_WrapperPacket lacks required fields: "
                                + ", ".join(packet.FindInitializationErrors()))
    return packet


def check_packet(packet: pb.SSL_WrapperPacket, field: FieldLayout | None = None) -> None:
    """Raise :class:`VisionPacketError` (with its reason) unless a team server on ``field``
    (default: SSL 2013) should take ``packet`` in; see the module's docstring."""
    if not packet.HasField("detection") and not packet.HasField("geometry"):
        raise VisionPacketError("SSL_WrapperPacket carries neither detection nor geometry",
                                "empty")
    field = field if field is not None else FieldLayout()
    if packet.HasField("detection"):
        _check_detection(packet.detection, field)
    if packet.HasField("geometry"):
        _check_geometry(packet.geometry)


def _check_detection(det: pb.SSL_DetectionFrame, field: FieldLayout) -> None:
    for name in ("t_capture", "t_sent"):
        if not math.isfinite(getattr(det, name)):
            raise VisionPacketError(f"detection: {name} = {getattr(det, name)!r} s",
                                    "non_finite_time")
    latency = det.t_sent - det.t_capture
    if not 0.0 <= latency <= MAX_LATENCY_S:
        raise VisionPacketError(f"detection: t_sent - t_capture = {latency!r} s is outside "
                                f"0..{MAX_LATENCY_S} s", "bad_latency")
    reach_x = field.wall_half_length + OFF_FIELD_MARGIN
    reach_y = field.wall_half_width + OFF_FIELD_MARGIN
    objects = [("ball", b, ("confidence", "x", "y", "z")) for b in det.balls]
    objects += [(f"{colour} robot", r, ("confidence", "x", "y", "orientation"))
                for colour, robots in (("blue", det.robots_blue), ("yellow", det.robots_yellow))
                for r in robots]
    for what, item, names in objects:
        for name in names:
            value = getattr(item, name)
            if not math.isfinite(value):
                raise VisionPacketError(f"detection: {what} {name} = {value!r}",
                                        "non_finite_value")
        x, y = item.x / 1000.0, item.y / 1000.0
        if abs(x) > reach_x or abs(y) > reach_y:
            raise VisionPacketError(f"detection: {what} at ({x:.3g}, {y:.3g}) m is beyond the "
                                    f"walls (|x| <= {reach_x:.2f}, |y| <= {reach_y:.2f} m)",
                                    "off_field")


def _check_geometry(geometry: pb.SSL_GeometryData) -> None:
    f = geometry.field
    for name in ("field_length", "field_width", "goal_width", "goal_depth"):
        value = getattr(f, name) / 1000.0
        if not 0.0 < value <= MAX_FIELD_SIZE:
            raise VisionPacketError(f"geometry: {name} = {value!r} m is outside "
                                    f"(0, {MAX_FIELD_SIZE}] m", "bad_geometry")
    if not 0.0 <= f.boundary_width / 1000.0 <= MAX_FIELD_SIZE:
        raise VisionPacketError(f"geometry: boundary_width = {f.boundary_width} mm",
                                "bad_geometry")
    values = [v for line in f.field_lines
              for v in (line.p1.x, line.p1.y, line.p2.x, line.p2.y, line.thickness)]
    values += [v for arc in f.field_arcs
               for v in (arc.center.x, arc.center.y, arc.radius, arc.a1, arc.a2, arc.thickness)]
    values += [c.derived_camera_world_tz for c in geometry.calib]
    if not all(math.isfinite(v) for v in values):
        raise VisionPacketError("geometry: a field line, arc or camera value is not finite",
                                "bad_geometry")


def frame_from_detection(det: pb.SSL_DetectionFrame, ids: VisionIds, receive_ms: int,
                         turned: bool = False, min_confidence: float = 0.0) -> VisionFrame:
    """A detection as a ``VisionFrame`` on the receiver's clock (``receive_ms``: when the
    datagram arrived). ``turned``: the field's x axis points the other way in our world
    frame (blue defends the positive half, SSL's ``blue_team_on_positive_half``): x, y and θ
    are turned by π. Of several detections of one robot (or balls), the most confident
    counts; detections below ``min_confidence``, and robots without an orientation, do not.
    Take in only packets :func:`check_packet` accepts (a NaN time raises here).
    """
    latency_ms = max(0, round((det.t_sent - det.t_capture) * 1000.0))
    sign = -1.0 if turned else 1.0
    index = ids.index()
    robots: list[tuple[float, float, float] | None] = [None] * len(ids.robots)
    best = [min_confidence] * len(ids.robots)
    for colour, detections in (("blue", det.robots_blue), ("yellow", det.robots_yellow)):
        for robot in detections:
            i = index.get((colour, robot.robot_id)) if robot.HasField("robot_id") else None
            if (i is None or not robot.HasField("orientation") or robot.confidence < best[i]
                    or (robots[i] is not None and robot.confidence == best[i])):
                continue
            theta = robot.orientation + (math.pi if turned else 0.0)
            robots[i] = (sign * robot.x / 1000.0, sign * robot.y / 1000.0,
                         math.remainder(theta, 2 * math.pi))
            best[i] = robot.confidence
    ball = None
    confident = [b for b in det.balls if b.confidence >= min_confidence]
    if confident:
        b = max(confident, key=lambda b: b.confidence)  # the first of equals
        ball = (sign * b.x / 1000.0, sign * b.y / 1000.0)
    return VisionFrame(det.frame_number, receive_ms - latency_ms, receive_ms, tuple(robots),
                       ball)


def geometry_from_packet(geometry: pb.SSL_GeometryData) -> FieldGeometry:
    """The geometry message in SI units."""
    f = geometry.field
    lines = tuple(FieldLine(s.name, (s.p1.x / 1000.0, s.p1.y / 1000.0),
                            (s.p2.x / 1000.0, s.p2.y / 1000.0), s.thickness / 1000.0)
                  for s in f.field_lines)
    arcs = tuple(FieldArc(a.name, (a.center.x / 1000.0, a.center.y / 1000.0),
                          a.radius / 1000.0, a.a1, a.a2, a.thickness / 1000.0)
                 for a in f.field_arcs)
    return FieldGeometry(
        f.field_length / 1000.0, f.field_width / 1000.0, f.goal_width / 1000.0,
        f.goal_depth / 1000.0, f.boundary_width / 1000.0, lines, arcs,
        tuple(c.camera_id for c in geometry.calib),
        tuple(c.derived_camera_world_tz / 1000.0 if c.HasField("derived_camera_world_tz")
              else None for c in geometry.calib))
