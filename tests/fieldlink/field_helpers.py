"""Helpers for the field I/O tests, loopback only: free ports, the multicast-or-unicast
choice made once (multicast first; unicast 127.0.0.1 where the sandbox cannot join a group
on the loopback), polling with a deadline."""

from __future__ import annotations

import socket
import time

from fieldlink.vision_udp import DEFAULT_GROUP, VisionAddress


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _multicast_works(port: int) -> bool:
    """One datagram to the SSL group on the loopback, and back."""
    try:
        rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    except OSError:
        return False
    with rx, tx:
        try:
            rx.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            rx.bind((DEFAULT_GROUP, port))
            rx.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                          socket.inet_aton(DEFAULT_GROUP) + socket.inet_aton("127.0.0.1"))
            tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF,
                          socket.inet_aton("127.0.0.1"))
            rx.settimeout(0.5)
            tx.sendto(b"ping", (DEFAULT_GROUP, port))
            return rx.recv(16) == b"ping"
        except OSError:
            return False


_MULTICAST: list[bool] = []


def multicast_available() -> bool:
    if not _MULTICAST:
        _MULTICAST.append(_multicast_works(free_udp_port()))
    return _MULTICAST[0]


def loopback_vision_address() -> VisionAddress:
    """SSL-Vision's group on a free port of the loopback (unicast if multicast fails)."""
    port = free_udp_port()
    if multicast_available():
        return VisionAddress(DEFAULT_GROUP, port, "127.0.0.1")
    return VisionAddress("127.0.0.1", port, "127.0.0.1")


def wait_for(condition, timeout: float = 2.0, step: float = 0.002) -> bool:
    """Poll ``condition`` until it holds or ``timeout`` s pass."""
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(step)
    return True


# --- datagrams a team server must survive -------------------------------------------------
def _detection(**change) -> bytes:
    """A good detection (blue 0 and a ball near the centre), with ``change`` made to it:
    ``t_capture``/``t_sent`` (s), ``robot_x``/``robot_y``/``orientation``/``confidence``
    (blue 0, mm and rad), ``ball_x``/``ball_y`` (mm)."""
    from fieldlink import ssl_vision_wrapper_pb2 as pb

    packet = pb.SSL_WrapperPacket()
    det = packet.detection
    det.frame_number, det.camera_id = 7, 0
    det.t_capture = change.get("t_capture", 1000.0)
    det.t_sent = change.get("t_sent", 1000.04)
    det.robots_blue.add(confidence=change.get("confidence", 1.0), robot_id=0,
                        x=change.get("robot_x", 100.0), y=change.get("robot_y", -50.0),
                        orientation=change.get("orientation", 0.5), pixel_x=0.0, pixel_y=0.0)
    det.balls.add(confidence=1.0, x=change.get("ball_x", 0.0), y=change.get("ball_y", 10.0),
                  pixel_x=0.0, pixel_y=0.0)
    return packet.SerializeToString()


def _geometry(**change) -> bytes:
    from fieldlink.ssl_vision import geometry_packet
    from ubot_env.params import FieldParams

    packet = geometry_packet(FieldParams())
    size = packet.geometry.field
    for name in ("field_length", "field_width", "goal_width", "boundary_width"):
        if name in change:
            setattr(size, name, change[name])
    if "line_x" in change:
        size.field_lines[0].p1.x = change["line_x"]
    return packet.SerializeToString()


def _missing_required() -> bytes:
    from fieldlink import ssl_vision_wrapper_pb2 as pb

    packet = pb.SSL_WrapperPacket()
    packet.detection.frame_number = 3  # no t_capture, t_sent, camera_id
    return packet.SerializePartialToString()


NAN, INF = float("nan"), float("inf")
TEN_KM = 10_000_000.0  # mm


def bad_datagrams() -> list[tuple[str, str, bytes]]:
    """Every class of datagram a team server must drop: (reason it counts, what, bytes)."""
    return [
        ("bad_protobuf", "junk bytes", b"\xff\xfe not a packet \x00"),
        ("bad_protobuf", "a packet cut short", _detection()[:-7]),
        ("bad_protobuf", "required fields missing", _missing_required()),
        ("empty", "an empty datagram", b""),
        ("non_finite_time", "t_capture NaN", _detection(t_capture=NAN)),
        ("non_finite_time", "t_sent +inf", _detection(t_sent=INF)),
        ("non_finite_time", "t_capture -inf", _detection(t_capture=-INF)),
        ("bad_latency", "sent before captured", _detection(t_sent=999.0)),
        ("bad_latency", "five seconds late", _detection(t_sent=1005.0)),
        ("non_finite_value", "robot x NaN", _detection(robot_x=NAN)),
        ("non_finite_value", "robot y -inf", _detection(robot_y=-INF)),
        ("non_finite_value", "orientation NaN", _detection(orientation=NAN)),
        ("non_finite_value", "confidence NaN", _detection(confidence=NAN)),
        ("non_finite_value", "ball x +inf", _detection(ball_x=INF)),
        ("off_field", "a robot 10 km away", _detection(robot_x=TEN_KM)),
        ("off_field", "the ball 10 km away", _detection(ball_y=-TEN_KM)),
        ("off_field", "a robot just beyond the wall and margin", _detection(robot_y=3300.0)),
        ("bad_geometry", "a field of length 0", _geometry(field_length=0)),
        ("bad_geometry", "a negative width", _geometry(field_width=-4050)),
        ("bad_geometry", "a 1000 km field", _geometry(field_length=1_000_000_000)),
        ("bad_geometry", "a field line at NaN", _geometry(line_x=NAN)),
    ]


def good_detection() -> bytes:
    return _detection()


def loopback_referee_address():
    """The game controller's group on a free port of the loopback (unicast if multicast
    fails), as for vision."""
    from fieldlink.game_controller import DEFAULT_GROUP as GC_GROUP
    from fieldlink.game_controller import GameControllerAddress

    port = free_udp_port()
    return GameControllerAddress(GC_GROUP if multicast_available() else "127.0.0.1", port,
                                 "127.0.0.1")
