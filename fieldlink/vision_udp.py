"""SSL-Vision over UDP: a receiver for the multicast feed and a publisher of simulated frames.

SSL-Vision multicasts one ``SSL_WrapperPacket`` per datagram to 224.5.23.2:10006 (the
protocol's defaults); every SSL tool listens there. :class:`VisionReceiver` joins the
group on one interface and turns each datagram into a ``VisionFrame`` (or a geometry
update) on the team server's clock, once ``fieldlink.ssl_vision.check_packet`` has
accepted it (any other datagram is dropped and counted by reason, never raised);
:class:`VisionPublisher` sends our simulator's frames the same way, so SSL tools can watch
a simulated match and a team server can switch between simulated and real vision by its
address alone.

The interface is an address of the host's network card on the vision network; on one host
(a simulated field and a team server, or the tests) it is the loopback, 127.0.0.1, and the
publisher loops its datagrams back to local listeners (``IP_MULTICAST_LOOP``) with a TTL
of 1, so nothing leaves the machine. A unicast address (say 127.0.0.1) works too, for one
listener where multicast is unavailable.
"""

from __future__ import annotations

import errno
import ipaddress
import socket
from collections.abc import Callable
from dataclasses import dataclass, field

from fieldlink.ssl_vision import (
    FieldGeometry,
    TopCamera,
    VisionIds,
    VisionPacketError,
    check_packet,
    decode,
    detection_packet,
    frame_from_detection,
    geometry_from_packet,
    geometry_packet,
)
from teamserver.field import FieldLayout
from teamserver.vision import VisionFrame

DEFAULT_GROUP = "224.5.23.2"  # SSL-Vision's multicast group
DEFAULT_PORT = 10006  # SSL-Vision's detection and geometry port
MAX_DATAGRAM = 65536  # bytes; one packet per datagram


@dataclass(frozen=True)
class VisionAddress:
    """Where the vision feed goes: group (or unicast address), port, and the interface."""

    host: str = DEFAULT_GROUP
    port: int = DEFAULT_PORT
    interface: str = "127.0.0.1"  # the local address multicast is sent and joined on

    def __post_init__(self) -> None:
        kind = type(self).__name__  # (a subclass for another feed names itself)
        for name in ("host", "interface"):
            try:
                ipaddress.IPv4Address(getattr(self, name))
            except ValueError:
                raise ValueError(f"{kind}.{name} must be an IPv4 address "
                                 f"(got {getattr(self, name)!r})") from None
        if isinstance(self.port, bool) or not isinstance(self.port, int) \
                or not 1 <= self.port <= 65535:
            raise ValueError(f"{kind}.port must be 1..65535 (got {self.port!r})")

    @property
    def multicast(self) -> bool:
        return ipaddress.IPv4Address(self.host).is_multicast

    @classmethod
    def parse(cls, text: str, interface: str = "127.0.0.1") -> VisionAddress:
        """``"224.5.23.2:10006"`` or ``"224.5.23.2"`` (the default port)."""
        host, _, port = text.rpartition(":") if ":" in text else (text, "", "")
        return cls(host, int(port) if port else cls().port, interface)


def open_listener(address: VisionAddress) -> socket.socket:
    """A non-blocking UDP socket that hears ``address``: bound to the group and joined on
    the interface (multicast), or bound to the address (unicast); shared with other
    listeners on this host (SSL tools). Raises OSError (the socket closed)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if hasattr(socket, "SO_REUSEPORT"):  # several listeners on one host (SSL tools)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        # Bound to the group, only its datagrams arrive (not others on that port).
        sock.bind((address.host, address.port))
        if address.multicast:
            membership = socket.inet_aton(address.host) + socket.inet_aton(address.interface)
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, membership)
        sock.setblocking(False)
    except OSError:
        sock.close()
        raise
    return sock


def open_sender(address: VisionAddress) -> socket.socket:
    """A non-blocking UDP socket that sends to ``address``: multicast goes out on its
    interface with a TTL of 1 and loops back to this host's listeners."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    if address.multicast:
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF,
                        socket.inet_aton(address.interface))
    sock.setblocking(False)
    return sock


@dataclass
class ReceiverCounters:
    datagrams: int = 0
    detections: int = 0
    geometries: int = 0
    bad: int = 0  # datagrams dropped, for any reason
    # datagrams dropped by reason (fieldlink.ssl_vision.DROP_REASONS), each from its first
    dropped: dict[str, int] = field(default_factory=dict)
    receive_errors: int = 0  # the socket failed to hand over a datagram (an OSError)

    def drop(self, reason: str) -> None:
        self.bad += 1
        self.dropped[reason] = self.dropped.get(reason, 0) + 1


class VisionReceiver:
    """Listens to the vision feed; :meth:`poll` returns the frames that came in, never waiting.

    Args:
        address: the group (or unicast address) and port to listen on, and the interface.
        ids: which SSL robot each index of a ``VisionFrame`` is.
        now_ms: the team server's clock; each frame's capture time is placed on it.
        turned: our world frame is SSL's turned by π (blue defends the positive half).
        field: the field whose walls bound a detection (default: SSL 2013; the team
            server's own, not the geometry vision sends, which could be wrong too).
    ``geometry`` holds the latest field geometry (SI), once one has arrived. Datagrams that
    ``fieldlink.ssl_vision.check_packet`` refuses are dropped and counted in
    ``counters.dropped`` by reason.
    """

    def __init__(self, address: VisionAddress, ids: VisionIds, now_ms: Callable[[], int],
                 turned: bool = False, field: FieldLayout | None = None) -> None:
        self.address = address
        self.ids = ids
        self.now_ms = now_ms
        self.turned = turned
        self.field = field if field is not None else FieldLayout()
        self.geometry: FieldGeometry | None = None
        self.counters = ReceiverCounters()
        self.sock = open_listener(address)

    def fileno(self) -> int:
        return self.sock.fileno()

    def poll(self) -> list[VisionFrame]:
        """Every datagram waiting: detection frames (oldest first); geometry is kept."""
        frames = []
        while True:
            try:
                data = self.sock.recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # an ICMP error queued on the socket, say: the next poll retries
                self.counters.receive_errors += 1
                break
            self.counters.datagrams += 1
            try:
                packet = decode(data)
                check_packet(packet, self.field)
            except VisionPacketError as exc:
                self.counters.drop(exc.reason)
                continue
            if packet.HasField("geometry"):
                self.geometry = geometry_from_packet(packet.geometry)
                self.counters.geometries += 1
            if packet.HasField("detection"):
                frames.append(frame_from_detection(packet.detection, self.ids, self.now_ms(),
                                                   self.turned))
                self.counters.detections += 1
        return frames

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> VisionReceiver:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class VisionPublisher:
    """Sends vision frames as SSL-Vision does: a detection per frame, geometry now and then.

    Args:
        address: where to send (SSL-Vision's group and port by default).
        ids: which SSL robot each index of a frame is.
        field: the field whose geometry is sent.
        epoch_s: added to the frames' ms to make SSL's capture and send times (s); a
            simulated field passes the wall time at its start, so SSL tools show real dates.
        geometry_every: a geometry packet before the first frame and after every this many.
    """

    def __init__(self, address: VisionAddress, ids: VisionIds, field: FieldLayout,
                 epoch_s: float = 0.0, geometry_every: int = 60,
                 camera: TopCamera | None = None) -> None:
        self.address = address
        self.ids = ids
        self.camera = camera if camera is not None else TopCamera()
        self.epoch_s = epoch_s
        self.geometry_every = geometry_every
        self._geometry = geometry_packet(field, self.camera).SerializeToString()
        self._published = 0
        self.datagrams = 0
        self.send_errors = 0
        self.sock = open_sender(address)

    def publish(self, frame: VisionFrame, sent_ms: int | None = None) -> None:
        """Send ``frame`` (times on the sender's ms clock); ``sent_ms`` defaults to its
        arrival time, so the receiver sees the latency the frame had."""
        if self._published % self.geometry_every == 0:
            self._send(self._geometry)
        self._published += 1
        sent = frame.arrival_ms if sent_ms is None else sent_ms
        packet = detection_packet(frame, self.ids, self.epoch_s + frame.capture_ms / 1000.0,
                                  self.epoch_s + sent / 1000.0, self.camera)
        self._send(packet.SerializeToString())

    def _send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, (self.address.host, self.address.port))
            self.datagrams += 1
        except OSError as exc:  # a full buffer or no route: a lost frame, as UDP loses them
            if exc.errno not in (errno.EAGAIN, errno.ENOBUFS, errno.ENETUNREACH,
                                 errno.ECONNREFUSED):
                raise
            self.send_errors += 1

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> VisionPublisher:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
