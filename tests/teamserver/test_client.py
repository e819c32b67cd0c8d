"""The team server's client: command rate, vision age, ball handling sent once and acked."""

import math

import pytest

from controllers.packets import decode_command
from ubot_env.arena import Arena
from ubot_env.bluetooth_link import LinkParams


class _Tap:
    """A transport that records what the client writes and plays back what we feed it."""

    def __init__(self):
        self.sent, self.inbox, self.busy = [], b"", False

    def write(self, data):
        self.sent.append(data)

    def read(self):
        data, self.inbox = self.inbox, b""
        return data

    def ready(self):
        return not self.busy


def _client(rate=60, latency=13):
    from teamserver.client import RobotClient

    tap = _Tap()
    return RobotClient(0, tap, command_rate=rate, link_latency_ms=latency), tap


def test_commands_go_out_at_the_command_rate_only_when_the_radio_is_free():
    client, tap = _client(rate=60)
    client.set_target(1.0, 2.0, 0.5)
    for ms in range(0, 1000, 2):
        client.update(ms)
    assert len(tap.sent) == 60
    tap.busy = True
    for ms in range(1000, 1100, 2):
        client.update(ms)
    assert len(tap.sent) == 60 and client.counters.commands_skipped_busy > 0


def test_each_command_carries_the_newest_vision_and_its_age():
    client, tap = _client(latency=13)
    client.on_vision(100, (0.5, -0.2, 1.0))
    client.on_vision(80, (9.0, 9.0, 0.0))  # older than what we have: ignored
    client.update(140)
    cmd = decode_command(tap.sent[-1])
    assert (cmd.vision_x, cmd.vision_y) == (0.5, -0.2) and cmd.has_vision
    assert cmd.vision_age == pytest.approx(0.053)  # 40 ms old + 13 ms on the radio
    assert not cmd.has_target and not cmd.has_ball_handling
    client.update(2000)  # the frame is now older than the 3-digit age allows
    assert not decode_command(tap.sent[-1]).has_vision


def test_bad_intents_raise_clearly():
    client, _ = _client()
    with pytest.raises(ValueError, match="target x must be finite"):
        client.set_target(math.nan, 0.0, 0.0)
    with pytest.raises(ValueError, match="kick must be"):
        client.set_ball(kick="sometimes")
    with pytest.raises(ValueError, match="BallIntent.dribbler"):
        client.set_ball(dribbler=12)


def _robot_with_ball(seed=0):
    arena = Arena(1, vision="ssl")
    arena.reset(seed=seed, poses=[(0.0, 0.0, 0.0)])
    arena.world.set_ball(*arena.world.ball_at_mouth(0))
    arena.clients[0].set_target(0.0, 0.0, 0.0)
    arena.clients[0].set_ball(dribbler=9)
    arena.run_ms(300)
    return arena


def test_a_kick_goes_out_once_and_a_repeat_kicks_again():
    arena = _robot_with_ball()
    client = arena.clients[0]
    client.set_ball(kick="now", kick_force=9)
    arena.run_ms(1000)
    assert len(arena.world.kicks) == 1 and arena.world.kicks[0][3] == pytest.approx(2.8, rel=0.02)
    arena.world.set_ball(*arena.world.ball_at_mouth(0))  # put the ball back in the mouth
    arena.run_ms(1000)
    assert len(arena.world.kicks) == 1  # no second kick without a second request
    client.set_ball(kick="now", kick_force=5)
    arena.run_ms(1000)
    assert [k[2] for k in arena.world.kicks] == [9, 5]


def test_kick_on_ball_stays_armed_until_the_ball_arrives():
    arena = Arena(1, vision="ssl", link=LinkParams(loss=0.2))
    arena.reset(seed=3, poses=[(0.0, 0.0, 0.0)], ball=(1.0, 0.0))
    client = arena.clients[0]
    client.set_target(0.0, 0.0, 0.0)
    client.set_ball(dribbler=9, kick="on_ball", kick_force=7)
    arena.run_ms(1500)
    assert not arena.world.kicks  # armed, the ball is a metre away
    arena.world.set_ball(1.0, 0.0, -1.0, 0.0)  # rolls into the mouth
    arena.run_ms(1500)
    assert len(arena.world.kicks) == 1 and arena.world.kicks[0][2] == 7
