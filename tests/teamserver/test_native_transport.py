"""teamserver.client.native_transport: the client's byte pipe, native when it can be, the
same either way."""

import pytest

from controllers.packets import COMMAND_LENGTH
from teamserver.client import NativeTransport, RobotClient, native_transport


class _Pipe:
    """A plain Transport: what was written, what is waiting to be read, a busy flag."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []
        self.waiting = b""
        self.busy = False

    def write(self, data: bytes) -> None:
        self.sent.append(data)

    def read(self) -> bytes:
        data, self.waiting = self.waiting, b""
        return data

    def ready(self) -> bool:
        return not self.busy


def test_a_native_transport_is_used_as_it_is_and_any_other_is_called_through():
    from ubot_env.arena import Arena  # the simulator's LinkEnd is a NativeTransport

    native = Arena(2).clients[0].transport
    assert isinstance(native, NativeTransport) and native_transport(native) is native
    pipe = _Pipe()
    wrapped = native_transport(pipe)
    assert isinstance(wrapped, NativeTransport) and wrapped is not pipe
    wrapped.write(b"abc")
    assert pipe.sent == [b"abc"]
    pipe.waiting = b"xyz"
    assert wrapped.read() == b"xyz" and wrapped.read() == b""
    pipe.busy = True
    assert wrapped.ready() is False


def test_the_base_class_says_what_is_missing():
    with pytest.raises(NotImplementedError):
        NativeTransport().read()


def test_a_client_keeps_the_transport_it_was_given_and_writes_through_the_new_one():
    first, second = _Pipe(), _Pipe()
    client = RobotClient(0, first, command_rate=50)
    assert client.transport is first
    client.update(0)
    assert len(first.sent) == 1 and len(first.sent[0]) == COMMAND_LENGTH
    second.busy = True
    client.transport = second
    assert client.transport is second
    client.update(20)  # due, but the new radio is busy: counted, nothing written
    assert client.counters.commands_skipped_busy == 1 and not second.sent
    second.busy = False
    client.send_raw(b"T1\n")
    client.update(40)
    assert second.sent[0] == b"T1\n" and len(second.sent[1]) == COMMAND_LENGTH
    assert len(first.sent) == 1
