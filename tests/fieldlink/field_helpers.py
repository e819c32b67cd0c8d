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
