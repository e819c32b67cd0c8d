"""A simulated field's game controller: the simulator's referee decisions as SSL Referee messages.

``fieldlink.simulated_field.SimulatedField`` runs the referee of ``ubot_env.referee``, which
restarts play in the world itself (after a goal it puts the robots in the kick-off
formation and the ball on the centre spot; a ball out or stuck is put back). What a real
game controller would say about each of its events, :class:`SimulatedGameController`
multicasts (``fieldlink.game_controller.GameControllerPublisher``, 224.5.23.1:10003 on the
loopback by default), so a team server in field mode plays a refereed match end to end:

- the first kick-off, at the start: PREPARE_KICKOFF_<team>, then NORMAL_START ``prepare_s``
  later (the stage is NORMAL_FIRST_HALF from then);
- a goal: the new score and STOP; PREPARE_KICKOFF_<the conceding team> ``stop_s`` later;
  NORMAL_START ``prepare_s`` after that;
- a ball out, a stuck ball: STOP; FORCE_START ``stop_s`` later (the ball is free for either
  team, as the simulator's referee leaves it);
- ``duration_s`` of the first half played: stage POST_GAME, HALT.

A message goes out at once for each new command and every ``period_ms`` (100 ms, ours)
otherwise, with the stage's time left (the rules' ``duration_s`` less the match time since
the first NORMAL_START), the score, and a ``source_identifier`` of its own. There are no
cards or free kicks: the simulator's referee calls no fouls.
"""

from __future__ import annotations

import uuid

from fieldlink.game_controller import (
    GameControllerAddress,
    GameControllerPublisher,
    referee_packet,
)
from ubot_env.referee import MatchEvent

STOP_S = 1.0  # s of STOP before a restart (ours; real game controllers wait a few s)
PREPARE_S = 1.0  # s from PREPARE_KICKOFF to NORMAL_START (ours)
PERIOD_MS = 100  # ms between repeats of the current command (ours)


class SimulatedGameController:
    """Turns the simulator's ``MatchEvent``s into Referee messages (module table).

    Args:
        address: where the messages go.
        duration_s: the first half's length (the stage's time left).
        epoch_s: added to the match's ms to make the messages' UNIX times (s).
        stop_s, prepare_s, period_ms: as the module's constants.
    """

    def __init__(self, address: GameControllerAddress, duration_s: float, epoch_s: float = 0.0,
                 stop_s: float = STOP_S, prepare_s: float = PREPARE_S,
                 period_ms: int = PERIOD_MS) -> None:
        self.publisher = GameControllerPublisher(address)
        self.duration_ms = int(round(duration_s * 1000))
        self.epoch_s = epoch_s
        self.stop_ms, self.prepare_ms = int(stop_s * 1000), int(prepare_s * 1000)
        self.period_ms = period_ms
        self.source = str(uuid.uuid4())
        self.stage = "NORMAL_FIRST_HALF_PRE"
        self.command, self.counter, self.command_ms = "HALT", 0, 0
        self.score = (0, 0)
        self.issued: list[tuple[int, str]] = []  # (match ms, command), every command issued
        self._pending: list[tuple[int, str]] = []  # (due match ms, command), in order
        self._half_start_ms: int | None = None
        self._sent_ms: int | None = None

    def on_event(self, event: MatchEvent, score: tuple[int, int]) -> None:
        """What the game controller says about one of the simulator referee's events."""
        now = event.time_ms
        self.score = score
        if self.stage == "POST_GAME":
            return
        if event.kind == "goal":
            self._pending = []
            self._issue("STOP", now)
        elif event.kind == "kickoff":
            delay = self.stop_ms if self.command == "STOP" else 0
            self._pending = [(now + delay, f"PREPARE_KICKOFF_{event.team.upper()}"),
                             (now + delay + self.prepare_ms, "NORMAL_START")]
        else:  # ball_out, stuck: the simulator has put the ball back
            self._issue("STOP", now)
            self._pending = [(now + self.stop_ms, "FORCE_START")]
        self.tick(now)

    def tick(self, now_ms: int) -> None:
        """Issue what is due at match time ``now_ms`` and send the current state if a
        command is new or ``period_ms`` have passed."""
        while self._pending and self._pending[0][0] <= now_ms:
            _, command = self._pending.pop(0)
            self._issue(command, now_ms)
        if self.stage == "NORMAL_FIRST_HALF" and self._time_left_ms(now_ms) <= 0:
            self.stage, self._pending = "POST_GAME", []
            self._issue("HALT", now_ms)
        if self._sent_ms is None or now_ms - self._sent_ms >= self.period_ms:
            self._send(now_ms)

    def _time_left_ms(self, now_ms: int) -> int:
        start = self._half_start_ms if self._half_start_ms is not None else now_ms
        return self.duration_ms - (now_ms - start)

    def _issue(self, command: str, now_ms: int) -> None:
        self.command, self.command_ms = command, now_ms
        self.counter += 1
        self.issued.append((now_ms, command))
        if command == "NORMAL_START" and self.stage == "NORMAL_FIRST_HALF_PRE":
            self.stage, self._half_start_ms = "NORMAL_FIRST_HALF", now_ms
        self._sent_ms = None  # a new command goes out at once

    def _send(self, now_ms: int) -> None:
        us = lambda ms: round((self.epoch_s + ms / 1000.0) * 1e6)  # noqa: E731
        timed = self.stage == "NORMAL_FIRST_HALF"
        self.publisher.send(referee_packet(
            stage=self.stage, command=self.command, command_counter=self.counter,
            sent_us=us(now_ms), command_us=us(self.command_ms), score=self.score,
            stage_time_left_s=self._time_left_ms(now_ms) / 1000.0 if timed else None,
            source=self.source))
        self._sent_ms = now_ms

    def close(self) -> None:
        self.publisher.close()
