"""The serial transport on a pseudo-terminal pair, a simulated robot's port on the other end:
bytes both ways, a RobotClient on it, a dropped and restored link."""

import time

import pytest

from controllers.link import FrameParser
from controllers.packets import CommandPacket, StatusPacket, encode_status
from fieldlink.serial_transport import SerialParams, SerialTransport
from fieldlink.simulated_field import PtyPort
from teamserver.client import RobotClient
from tests.fieldlink.field_helpers import wait_for

FAST = dict(reconnect_interval=0.05, write_timeout=0.01)


class EchoRobot:
    """The robot's end of the port: answers every command with a status packet echoing its
    target (what a robot that reached it at once would report)."""

    def __init__(self, port: PtyPort) -> None:
        self.port = port
        self.parser = FrameParser.for_robot()
        self.commands: list[CommandPacket] = []

    def pump(self) -> None:
        for frame in self.parser.feed(self.port.read()):
            if isinstance(frame, CommandPacket):
                self.commands.append(frame)
                self.port.write(encode_status(StatusPacket(
                    frame.target_x, frame.target_y, frame.target_theta, frame.target_x,
                    frame.target_y, frame.target_theta, 0, 0, False, 0)))


@pytest.fixture
def port(tmp_path):
    p = PtyPort(tmp_path / "rfcomm0")
    yield p
    p.close()


def _transport(port: PtyPort, **kw) -> SerialTransport:
    t = SerialTransport(SerialParams(str(port.path), **{**FAST, **kw}))
    assert t.wait_connected(2.0)
    return t


def test_bytes_go_both_ways_without_waiting(port) -> None:
    with _transport(port) as t:
        assert t.read() == b""  # nothing there: returns at once
        assert t.ready()
        t.write(b"$hello.")
        got = []
        assert wait_for(lambda: got.append(port.read()) or b"".join(got) == b"$hello.")
        port.write(b"#status.")
        back = []
        assert wait_for(lambda: back.append(t.read()) or b"".join(back) == b"#status.")
        assert t.counters.bytes_out == 7 and t.counters.bytes_in == 8
        assert t.counters.connects == 1 and t.counters.reconnects == 0


def test_ready_waits_for_the_bytes_time_on_the_wire(port) -> None:
    with _transport(port, baud=1200) as t:  # 120 bytes/s
        t.write(b"$" + b"0" * 35 + b".")  # 37 bytes: about 0.31 s on the wire
        assert not t.ready()
        assert wait_for(t.ready, timeout=1.0)


def test_a_write_that_went_out_counts_as_sent_however_slow_the_machine(port, monkeypatch) -> None:
    """A loaded machine can deschedule the loop for longer than ``write_timeout`` in the
    middle of a write. The bytes went out all the same: they are not counted as dropped
    (pyserial's own timed write calls that a timeout; CI met it)."""
    import serial.serialutil

    from fieldlink import serial_transport

    clock = iter(range(0, 10**6, 1))  # every reading of the clock is a second later
    slow = lambda: float(next(clock))  # noqa: E731
    with _transport(port) as t:
        monkeypatch.setattr(serial_transport.time, "monotonic", slow)
        monkeypatch.setattr(serial.serialutil.Timeout, "TIME", staticmethod(slow))
        frame = b"$" + b"1" * 35 + b"."
        t.write(frame)
        monkeypatch.undo()
        got = []
        assert wait_for(lambda: got.append(port.read()) or b"".join(got) == frame)
        assert t.counters.bytes_out == 37
        assert t.counters.bytes_dropped == 0 and t.counters.write_timeouts == 0


def test_bytes_nobody_reads_are_dropped_and_counted_exactly(port) -> None:
    """The robot stops reading (its Bluetooth module is wedged): the terminal fills, writes
    give up after ``write_timeout`` and count what did not go, to the byte."""
    frame = b"$" + b"2" * 35 + b"."
    with _transport(port) as t:
        longest, n = 0.0, 0
        while t.counters.write_timeouts < 3 and n < 100_000:
            start = time.monotonic()
            t.write(frame)
            longest = max(longest, time.monotonic() - start)
            n += 1
        assert t.counters.write_timeouts >= 3
        assert t.counters.bytes_out + t.counters.bytes_dropped == n * len(frame)
        assert longest < 0.5  # about write_timeout (0.01 s), plus a loaded machine's slack
        received = []
        assert wait_for(lambda: received.append(port.read()) or
                        sum(map(len, received)) >= t.counters.bytes_out)
        time.sleep(0.05)
        received.append(port.read())
        assert sum(map(len, received)) == t.counters.bytes_out  # what was counted sent arrived


def test_a_robot_client_drives_the_robot_through_the_port(port) -> None:
    robot = EchoRobot(port)
    with _transport(port) as t:
        client = RobotClient(0, t)
        client.set_target(0.45, -0.12, 1.5)
        start = time.monotonic()
        while client.counters.statuses < 5 and time.monotonic() - start < 2.0:
            client.update(int((time.monotonic() - start) * 1000))
            robot.pump()
            time.sleep(0.002)
        assert client.counters.statuses >= 5
        assert robot.commands[0].target_x == pytest.approx(0.45)
        assert (client.status.x, client.status.y) == pytest.approx((0.45, -0.12))
        assert client.parser.dropped == {} and robot.parser.dropped == {}


def test_a_dropped_link_reconnects_and_the_client_keeps_its_state(port) -> None:
    robot = EchoRobot(port)
    with _transport(port) as t:
        client = RobotClient(0, t)
        client.set_target(1.0, 0.5, 0.0)
        t0 = time.monotonic()

        def run(seconds: float, until=lambda: False) -> float:
            """Drive the loop; the longest single update (s)."""
            end, longest = time.monotonic() + seconds, 0.0
            while time.monotonic() < end and not until():
                tick = time.monotonic()
                client.update(int((tick - t0) * 1000))
                longest = max(longest, time.monotonic() - tick)
                robot.pump()
                time.sleep(0.002)
            return longest

        run(0.3)
        before = client.counters.statuses
        assert before > 0 and t.connected

        port.drop()  # the Bluetooth link goes
        longest = run(0.3)
        assert not t.connected
        assert t.counters.disconnects == 1
        assert longest < 0.05  # the loop was never held up by the dead port
        skipped = client.counters.commands_skipped_busy
        assert skipped > 5  # commands came due while it was down: counted, not sent
        statuses_down = client.counters.statuses

        port.restore()  # ... and comes back (a new terminal behind the same path)
        run(2.0, until=lambda: t.connected and client.counters.statuses > statuses_down + 5)
        assert t.connected and t.counters.reconnects == 1
        assert client.counters.statuses > statuses_down + 5
        assert client.target == (1.0, 0.5, 0.0)  # the client's state survived
        assert robot.commands[-1].target_x == pytest.approx(1.0)
        assert robot.parser.dropped == {}


def test_a_port_that_is_not_there_yet_is_waited_for(tmp_path) -> None:
    path = tmp_path / "rfcomm1"
    with SerialTransport(SerialParams(str(path), **FAST)) as t:
        assert not t.wait_connected(0.1)
        assert "rfcomm1" in (t.last_error or "")
        t.write(b"$lost.")
        assert t.read() == b"" and not t.ready()
        assert t.counters.bytes_dropped == 6
        port = PtyPort(path)
        try:
            assert t.wait_connected(2.0)
            assert t.counters.connects == 1 and t.counters.reconnects == 0
        finally:
            port.close()


def test_stale_bytes_from_before_the_connection_are_discarded(port) -> None:
    port.write(b"#old.old.old")
    with _transport(port) as t:
        time.sleep(0.02)
        assert t.read() == b""


@pytest.mark.parametrize("bad", [dict(port=""), dict(port="/dev/x", baud=0),
                                 dict(port="/dev/x", write_timeout=0.0),
                                 dict(port="/dev/x", reconnect_interval=-1.0)])
def test_serial_params_refuse_nonsense(bad) -> None:
    with pytest.raises(ValueError):
        SerialParams(**bad)
