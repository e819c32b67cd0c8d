"""What our robots do under each game-controller command: the rule table (pure), the slow
targets clear of the ball, the cards, and the orders carried out on a team server's
clients (HALT written at once)."""

import math
from dataclasses import replace

import pytest

from controllers.packets import KICK_NONE, decode_command
from fieldlink.game_commands import (
    PARK_X,
    STOP_CLEARANCE,
    STOP_REACH,
    STOP_SPEED,
    RefereedPlay,
    slow_target,
    team_orders,
)
from fieldlink.game_controller import GameState, TeamState
from teamserver.client import RobotClient
from teamserver.observation import VisionTracker
from ubot_env.params import FieldParams
from ubot_env.referee import MatchRules
from ubot_env.vision import VisionFrame

FIELD, RULES = FieldParams(), MatchRules()
NO_CARDS = TeamState()


def _state(command: str, blue: TeamState = NO_CARDS, yellow: TeamState = NO_CARDS,
           **kw) -> GameState:
    return GameState("NORMAL_FIRST_HALF", command, 1, 0, 0, blue, yellow, **kw)


def _modes(orders) -> tuple[str, str]:
    return orders[0].mode, orders[1].mode


@pytest.mark.parametrize("command, prepared, in_play, blue, yellow", [
    ("HALT", None, False, ("halt", "halt"), ("halt", "halt")),
    ("STOP", None, False, ("stop", "stop"), ("stop", "stop")),
    ("TIMEOUT_BLUE", None, False, ("stop", "stop"), ("stop", "stop")),
    ("BALL_PLACEMENT_YELLOW", None, False, ("stop", "stop"), ("stop", "stop")),
    ("FORCE_START", None, False, ("play", "play"), ("play", "play")),
    ("PREPARE_KICKOFF_BLUE", None, False, ("move", "move"), ("move", "move")),
    ("NORMAL_START", ("KICKOFF", "blue"), False, ("play", "play"), ("move", "move")),
    ("NORMAL_START", ("KICKOFF", "blue"), True, ("play", "play"), ("play", "play")),
    ("NORMAL_START", None, False, ("play", "play"), ("play", "play")),
    ("DIRECT_FREE_YELLOW", None, False, ("stop", "stop"), ("play", "play")),
    ("DIRECT_FREE_YELLOW", None, True, ("play", "play"), ("play", "play")),
    ("INDIRECT_FREE_BLUE", None, False, ("play", "play"), ("stop", "stop")),
    ("PREPARE_PENALTY_YELLOW", None, False, ("move", "move"), ("move", "move")),
])
def test_the_rule_table(command, prepared, in_play, blue, yellow) -> None:
    state = _state(command)
    for team, want in (("blue", blue), ("yellow", yellow)):
        assert _modes(team_orders(state, team, prepared, (0.0, 0.0), in_play, FIELD,
                                  RULES)) == want, team


def test_no_referee_heard_halts() -> None:
    assert _modes(team_orders(None, "blue", None, None, False, FIELD, RULES)) == \
        ("halt", "halt")


def test_kick_off_places_are_the_envs_formation() -> None:
    kick = team_orders(_state("PREPARE_KICKOFF_YELLOW"), "yellow", None, (0.0, 0.0), False,
                       FIELD, RULES)
    # Yellow's frame is the world turned by π: its kicker stands at +0.25 m.
    assert kick[0].pose == pytest.approx((0.25, 0.0, math.pi)) and kick[0].near_ball
    assert not kick[1].near_ball
    defend = team_orders(_state("PREPARE_KICKOFF_YELLOW"), "blue", None, (0.0, 0.0), False,
                         FIELD, RULES)
    assert defend[0].pose == pytest.approx(RULES.defending_formation[0])
    assert not defend[0].near_ball


def test_penalty_places() -> None:
    ball = (FIELD.half_length - 0.75, 0.0)  # blue kicks at yellow's goal (+x)
    kick = team_orders(_state("PREPARE_PENALTY_BLUE"), "blue", None, ball, False, FIELD, RULES)
    assert kick[0].pose[:2] == pytest.approx((ball[0] - 0.25, 0.0)) and kick[0].near_ball
    assert kick[1].pose[0] <= ball[0] - 1.0
    keep = team_orders(_state("PREPARE_PENALTY_BLUE"), "yellow", None, ball, False, FIELD,
                       RULES)
    assert keep[0].pose[0] == pytest.approx(FIELD.half_length - 0.09)  # on its goal line
    assert keep[1].pose[0] <= ball[0] - 1.0  # behind the ball, seen from the goal


def test_cards_take_robots_off() -> None:
    yellow_card = TeamState(yellow_cards=1, yellow_card_left_s=(80.0,))
    orders = team_orders(_state("FORCE_START", blue=yellow_card), "blue", None, None, False,
                         FIELD, RULES)
    assert orders[0].mode == "play" and orders[1].parked
    park = orders[1].pose
    assert park[0] == pytest.approx(PARK_X[1]) and park[1] < -FIELD.half_width  # outside
    assert abs(park[1]) + 0.09 < FIELD.wall_half_width  # and inside the walls
    spent = TeamState(yellow_cards=1, yellow_card_left_s=(0.0,))
    assert _modes(team_orders(_state("FORCE_START", blue=spent), "blue", None, None, False,
                              FIELD, RULES)) == ("play", "play")
    both = TeamState(red_cards=1, yellow_cards=1, yellow_card_left_s=(5.0,))
    orders = team_orders(_state("STOP", yellow=both), "yellow", None, None, False, FIELD,
                         RULES)
    assert orders[0].parked and orders[1].parked
    assert orders[0].pose[1] > FIELD.half_width  # yellow's −y is the world's +y
    assert _modes(team_orders(_state("HALT", yellow=both), "yellow", None, None, False, FIELD,
                              RULES)) == ("halt", "halt")  # HALT halts the parked too


def test_slow_targets_keep_the_stop_rules() -> None:
    here = (-1.0, 0.0, 0.0)
    target = slow_target(here, (0.0, 0.0, 0.3), ((0.0, 0.0), (0.0, 0.0)), FIELD)
    assert math.dist(target[:2], here[:2]) <= STOP_REACH + 1e-9
    assert target[2] == 0.3
    near = slow_target((0.1, 0.0, 0.0), (0.05, 0.0, 0.0), ((0.0, 0.0), (0.0, 0.0)), FIELD)
    assert math.dist(near[:2], (0.0, 0.0)) == pytest.approx(STOP_CLEARANCE)  # pushed out
    # The placement's line: clear of every point between the ball and the position.
    line = ((0.0, 0.0), (1.0, 0.0))
    out = slow_target((0.5, 0.1, 0.0), (0.5, 0.0, 0.0), line, FIELD)
    assert abs(out[1]) == pytest.approx(STOP_CLEARANCE) and out[0] == pytest.approx(0.5)
    # The firmware's position loop makes no more than the rule allows of that reach.
    from controllers.config import TRANSLATION_GAINS

    assert TRANSLATION_GAINS.kp * STOP_REACH < STOP_SPEED


# --- carried out on a team server's clients ----------------------------------------------
class ListTransport:
    def __init__(self) -> None:
        self.sent = bytearray()

    def write(self, data: bytes) -> None:
        self.sent += data

    def read(self) -> bytes:
        return b""

    def ready(self) -> bool:
        return True


class FakeReceiver:
    def __init__(self) -> None:
        self.state = None
        self.queue: list[GameState] = []
        from fieldlink.game_controller import GameControllerCounters

        self.counters = GameControllerCounters()

    def poll(self):
        out, self.queue = self.queue, []
        if out:
            self.state = out[-1]
        return out


class FakeServer:
    def __init__(self) -> None:
        self.agents = ("blue_0", "blue_1")
        self.clients = {a: RobotClient(i, ListTransport()) for i, a in enumerate(self.agents)}
        self.tracker = VisionTracker(4)
        poses = ((-1.0, 0.0, 0.0), (-0.2, 0.1, 0.0))
        for client, pose in zip(self.clients.values(), poses, strict=True):
            client.on_vision(0, pose)
        self.see_ball((0.0, 0.0))

    def see_ball(self, ball) -> None:
        self.tracker.on_frame(VisionFrame(1, 0, 0, (None,) * 4, ball))


def test_halt_is_written_at_once_and_held() -> None:
    server, rx = FakeServer(), FakeReceiver()
    play = RefereedPlay(rx, "blue")
    for client in server.clients.values():
        client.set_target(1.0, 1.0, 0.0)
        client.set_ball(dribbler=9, kick_force=5, kick="on_ball")
    rx.queue.append(_state("HALT"))
    play.service(server, 100)
    for client, here in zip(server.clients.values(), ((-1.0, 0.0), (-0.2, 0.1)), strict=True):
        stop = decode_command(bytes(client.transport.sent))  # written before any update
        assert (stop.target_x, stop.target_y) == pytest.approx(here, abs=1e-3)
        assert (stop.dribbler, stop.kick_force, stop.kick_command) == (0, 0, KICK_NONE)
        assert client.target[:2] == pytest.approx(here)
        assert client.ball.dribbler == 0 and client.ball.kick_command == KICK_NONE
    assert play.counters.halts_written == 2
    # The policy's next action is overruled at the decision; nothing more is written at once.
    server.clients["blue_0"].set_target(2.0, 0.0, 0.0)
    play.enforce(server)
    assert server.clients["blue_0"].target[:2] == pytest.approx((-1.0, 0.0))
    assert play.counters.halts_written == 2 and play.counters.decisions == {"halt": 2}


def test_stop_keeps_the_policy_slow_and_clear_and_restarts_reach_the_observation() -> None:
    server, rx = FakeServer(), FakeReceiver()
    play = RefereedPlay(rx, "blue")
    rx.queue.append(_state("STOP", blue=TeamState(score=2), yellow=TeamState(score=1)))
    play.service(server, 0)
    assert play.goals("blue") == (2, 1) and play.goals("yellow") == (1, 2)
    assert play.since_restart_s(1000) is None  # no restart yet
    for client in server.clients.values():
        client.set_target(0.0, 0.0, 0.0)  # the policy: at the ball
    play.enforce(server)
    for client in server.clients.values():
        assert math.dist(client.target[:2], (0.0, 0.0)) >= STOP_CLEARANCE - 1e-9
        assert math.dist(client.target[:2], client.vision[:2]) <= STOP_REACH + 1e-9
    rx.queue.append(replace(_state("DIRECT_FREE_BLUE", stage_time_left_s=60.0),
                            command_counter=2))
    play.service(server, 2000)
    for client in server.clients.values():
        client.set_target(0.0, 0.0, 0.0)
    play.enforce(server)  # our free kick: the policy plays
    assert server.clients["blue_1"].target == (0.0, 0.0, 0.0)
    assert play.since_restart_s(2500) == pytest.approx(0.5)
    assert play.time_left(0.9) == 1.0
    rx.queue.append(replace(_state("DIRECT_FREE_BLUE", stage_time_left_s=30.0),
                            command_counter=2))
    play.service(server, 3000)
    assert play.time_left(0.9) == pytest.approx(0.5)
    assert play.since_restart_s(3000) == pytest.approx(1.0)  # the same command: no restart


def test_the_defenders_wait_until_the_ball_is_in_play() -> None:
    server, rx = FakeServer(), FakeReceiver()
    play = RefereedPlay(rx, "blue")
    rx.queue.append(_state("DIRECT_FREE_YELLOW"))
    play.service(server, 0)
    assert _modes(play.orders(server)) == ("stop", "stop")
    server.see_ball((0.03, 0.0))
    assert _modes(play.orders(server)) == ("stop", "stop")
    server.see_ball((0.06, 0.0))  # moved 0.05 m: in play
    assert _modes(play.orders(server)) == ("play", "play")
