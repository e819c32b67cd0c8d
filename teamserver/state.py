"""A team server's bookkeeping for the robots it drives, the same in simulation and on a field.

:class:`TeamServerState` is what the 2v2 env (``ubot_env.soccer``, one state for all four
agents) and the field team server (``fieldlink.field_team``, one for its team's two) both
keep between packets: the vision tracker, which status packets it has read, the rules of
ball handling (one kick per ``"now"``; ``"on_ball"`` re-armed only after the robot's own
status packets showed the ball), how an action is checked, and how the observations are
built. It reads and writes only the robots' ``RobotClient``s and the vision frames given to
it, so a policy sees, and may say, exactly the same things in both.
"""

from __future__ import annotations

import math
import numbers
import reprlib
from collections.abc import Mapping, Sequence
from typing import Any, Final

import numpy as np
from mypy_extensions import mypyc_attr

from controllers.packets import StatusPacket
from teamserver.client import RobotClient, apply_command
from teamserver.field import FieldLayout
from teamserver.observation import (
    ACTION_FIELDS,
    ACTION_SIZE,
    OBS_SIZE,
    ActionCodec,
    ObservationBuilder,
    VisionTracker,
)
from teamserver.team_frame import TEAM_SIGN, TEAMS

_INF: Final = math.inf

AGENTS = ("blue_0", "blue_1", "yellow_0", "yellow_1")  # the vision frames' robot order


def shown(value: Any) -> str:
    """A repr short enough for an error message, whatever a caller passed."""
    return reprlib.repr(value)


def per_team(value: Any, team: str, teams: Sequence[str], name: str) -> Any:
    """``value`` for ``team``: the value itself, or its entry where it maps teams to values
    (then it must name exactly ``teams``)."""
    if not isinstance(value, Mapping):
        return value
    if set(value) != set(teams):
        raise ValueError(f"{name} per team must name exactly {', '.join(teams)} "
                         f"(got {shown(dict(value))})")
    return value[team]


def check_action(agent: str, action: Any) -> np.ndarray:
    """``action`` as ``ACTION_SIZE`` finite float64s, or a ValueError naming ``agent``.

    Real numbers only: bool and integers count as numbers; complex (numpy would drop the
    imaginary part), text (numpy would parse ``"0.5"``), dates and objects do not.
    """
    if type(action) is np.ndarray and action.shape == _ACTION_SHAPE \
            and action.dtype in _PLAIN_FLOATS:  # the usual action: what the checks below do
        a: np.ndarray = action.astype(np.float64)
        _check_finite(agent, a.tolist())
        return a
    try:
        a = np.asarray(action)
        if a.dtype.kind == "O":  # e.g. Python ints beyond int64 among floats
            items = a.ravel().tolist()
            if all(isinstance(v, numbers.Real | np.bool_) for v in items):
                a = np.array([float(v) for v in items]).reshape(a.shape)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{agent}: action must be {ACTION_SIZE} numbers "
                         f"(got {shown(action)})") from exc
    if a.dtype.kind not in "biuf":
        raise ValueError(f"{agent}: action must be {ACTION_SIZE} numbers (float, int or "
                         f"bool; got dtype {a.dtype}: {shown(action)})")
    if a.dtype.kind == "f" and a.dtype.itemsize > 8:
        with np.errstate(over="ignore"):  # a long double beyond float64 becomes inf: rejected
            a = a.astype(np.float64)
    else:  # nothing else overflows float64 (np.errstate costs five times the conversion)
        a = a.astype(np.float64)
    if a.shape != (ACTION_SIZE,):
        raise ValueError(f"{agent}: action must have shape ({ACTION_SIZE},) "
                         f"(got shape {a.shape})")
    _check_finite(agent, a.tolist())
    return a


_ACTION_SHAPE: Final = (ACTION_SIZE,)
_PLAIN_FLOATS: Final = (np.dtype(np.float32), np.dtype(np.float64), np.dtype(np.float16))


def _check_finite(agent: str, values: list[float]) -> None:
    """A ValueError naming ``agent`` and the fields unless every value is finite. On Python
    floats: for six numbers, a loop costs less than numpy's isfinite and any."""
    for v in values:
        if not -_INF < v < _INF:
            names = [ACTION_FIELDS[k][0] for k, v in enumerate(values) if not -_INF < v < _INF]
            raise ValueError(f"{agent}: action has non-finite values in {', '.join(names)} "
                             f"(got {values})")


@mypyc_attr(serializable=True)  # compiled: pickles without calling __init__
class TeamServerState:
    """The bookkeeping of a team server that drives ``agents`` (a subset of :data:`AGENTS`).

    Args:
        agents: the agents it drives, e.g. all four (the env) or ``("blue_0", "blue_1")``.
        field: the field's lines (the observations' scale, the action codec's targets).
        relative_targets, relative_reach: the action codec's (``ActionCodec``): one value
            for every team, or a mapping team -> value (``{"blue": True, "yellow": False}``)
            where the teams read their actions differently (:meth:`set_codec` changes a
            team's later).
        dribbler_level: the dribbler's level when an action turns it on (0..9).

    :meth:`attach` gives it the robots' clients (again after a new set of links);
    :meth:`on_frame` takes each vision frame, :meth:`note_statuses` looks at the status
    packets once a firmware tick, :meth:`apply` carries out checked actions and
    :meth:`observations` builds what the policies see.
    """

    def __init__(self, agents: Sequence[str], field: FieldLayout,
                 relative_targets: bool | Mapping[str, bool] = False,
                 relative_reach: float | Mapping[str, float] = 1.0,
                 dribbler_level: int = 9) -> None:
        agents = tuple(agents)
        unknown = [a for a in agents if a not in AGENTS]
        if unknown or not agents or len(set(agents)) != len(agents):
            raise ValueError(f"agents must be distinct names among {', '.join(AGENTS)} "
                             f"(got {agents!r})")
        self.agents = agents
        self.field = field
        self.dribbler_level = dribbler_level
        teams = tuple(dict.fromkeys(agent.split("_")[0] for agent in agents))
        self._codecs = {team: ActionCodec(field, per_team(relative_targets, team, teams,
                                                          "relative_targets"),
                                          per_team(relative_reach, team, teams, "relative_reach"))
                        for team in teams}
        self.builder = ObservationBuilder(field)
        self.tracker = VisionTracker(len(AGENTS))
        self.index = {agent: AGENTS.index(agent) for agent in agents}
        self.team = {agent: agent.split("_")[0] for agent in agents}
        self._slot = {agent: k for k, agent in enumerate(agents)}
        self._robot = [self.index[a] for a in agents]  # robot id (vision order) per slot
        self._teams = [self.team[a] for a in agents]
        self._sign = [TEAM_SIGN[t] for t in self._teams]
        self._mate = [r + 1 if r % 2 == 0 else r - 1 for r in self._robot]
        self._opponents = [(2, 3) if t == TEAMS[0] else (0, 1) for t in self._teams]
        # The observations: each team's pool of values one after another (teams in order of
        # their first agent), and where each slot's vector takes its entries from them.
        self._pool_teams = teams
        pool_size = len(self.builder.pool(1.0, self.builder.snapshot(
            [(None, False, 0.0)] * len(AGENTS), self.tracker, 0), (0, 0), 0.0))
        self._picks = [np.array(self.builder.picks(r, m, o, len(AGENTS)), dtype=np.intp)
                       + pool_size * teams.index(t)
                       for r, m, o, t in zip(self._robot, self._mate, self._opponents,
                                             self._teams, strict=True)]
        self._picks_for: dict[tuple[str, ...], np.ndarray] = {}  # agents asked for -> rows
        self._slot_codecs = [self._codecs[t] for t in self._teams]
        self._clients: list[RobotClient] = []
        self._saw_ball = [False] * len(agents)
        self._status_seen: list[StatusPacket | None] = [None] * len(agents)

    # --- how actions are read ------------------------------------------------------------------
    @property
    def codec(self) -> ActionCodec:
        """The one codec of every team it drives; a ValueError where the teams differ
        (:meth:`codec_of` gives each team's)."""
        first, *others = self._codecs.values()
        if any(other != first for other in others):
            raise ValueError(f"the teams read their actions differently ({self._codecs}): "
                             "ask codec_of(team)")
        return first

    def codec_of(self, team: str) -> ActionCodec:
        """How ``team``'s actions are read."""
        if team not in self._codecs:
            raise ValueError(f"this team server drives {', '.join(self._codecs)}, not {team!r}")
        return self._codecs[team]

    @property
    def codecs(self) -> dict[str, ActionCodec]:
        return dict(self._codecs)

    def set_codec(self, team: str, codec: ActionCodec) -> None:
        """Read ``team``'s actions with ``codec`` from now on (e.g. between matches, when the
        team is played by another policy)."""
        self.codec_of(team)
        if not isinstance(codec, ActionCodec):
            raise TypeError(f"codec must be an ActionCodec (got {type(codec).__name__})")
        self._codecs[team] = codec
        self._slot_codecs = [self._codecs[t] for t in self._teams]

    # --- the robots ---------------------------------------------------------------------------
    def attach(self, clients: Mapping[str, RobotClient], forget: bool = True) -> None:
        """Drive these clients (one per agent) from now on; unless ``forget`` is False, what
        was known (vision tracks, ball handling) is forgotten, as for new robots."""
        missing = [a for a in self.agents if a not in clients]
        if missing:
            raise ValueError(f"no client for {', '.join(missing)}")
        self._clients = [clients[a] for a in self.agents]
        if forget:
            self.restart()

    @property
    def clients(self) -> dict[str, RobotClient]:
        return dict(zip(self.agents, self._clients, strict=True))

    def restart(self) -> None:
        """After a restart that moved the robots (a kick-off): forget the vision tracks and
        the ball handling, as a team server does when robots are put down by hand."""
        self.tracker.reset()
        self._saw_ball = [False] * len(self.agents)
        self._status_seen = [None] * len(self.agents)

    def on_frame(self, frame) -> None:
        """A vision frame has arrived (``teamserver.vision.VisionFrame``)."""
        self.tracker.on_frame(frame)

    def note_statuses(self) -> None:
        """Remember which robots' status packets have shown the ball in the mouth since
        their kick-on-ball was armed (call once a firmware tick, or after reading links)."""
        seen, saw = self._status_seen, self._saw_ball
        for k, client in enumerate(self._clients):
            status = client.status
            if status is not seen[k]:
                seen[k] = status
                if status is not None and status.possession:
                    saw[k] = True

    # --- what the policies say ----------------------------------------------------------------
    def check_actions(self, actions: Any) -> dict[str, np.ndarray]:
        """Every action checked (:func:`check_action`) before any is used; an agent left out
        holds its target. Unknown agents and non-mappings raise, naming what was wrong."""
        if not isinstance(actions, Mapping):
            raise TypeError(f"actions must be a dict of agent -> action (got "
                            f"{type(actions).__name__})")
        checked = {}
        for agent, action in actions.items():
            if agent not in self._slot:
                raise ValueError(f"unknown agent {agent!r}; this team server drives "
                                 f"{', '.join(self.agents)}")
            checked[agent] = check_action(agent, action)
        return checked

    def apply(self, agent: str, action: np.ndarray) -> None:
        """Send a checked action's command to ``agent``'s robot."""
        k = self._slot[agent]
        codec = self._slot_codecs[k]
        self._saw_ball[k] = apply_command(self._clients[k], self._teams[k],
                                          codec.decode(action), codec.relative,
                                          self.dribbler_level, self._saw_ball[k])

    # --- what the policies see ----------------------------------------------------------------
    def observations(self, now_ms: int, score: tuple[int, int], time_left: float,
                     since_restart_s: float, agents: Sequence[str] | None = None
                     ) -> dict[str, np.ndarray]:
        """Each agent's observation vector now, in its team's frame.

        ``score`` is (blue, yellow); ``time_left`` the fraction of the match still to play;
        ``since_restart_s`` the time since the last kick-off or restart.
        """
        statuses: list[Any] = [(None, False, 0.0)] * len(AGENTS)
        for k, client in enumerate(self._clients):
            st = client.status
            if st is not None:
                statuses[self._robot[k]] = ((st.x, st.y, st.theta), st.possession,
                                            (now_ms - client.status_ms) / 1000.0)
        snap = self.builder.snapshot(statuses, self.tracker, now_ms)
        wanted = tuple(self.agents if agents is None else agents)
        picks = self._picks_for.get(wanted)
        if picks is None:  # the first call for these agents (a KeyError names one unknown)
            rows = [self._picks[self._slot[agent]] for agent in wanted]
            picks = np.array(rows, dtype=np.intp).reshape(len(rows), OBS_SIZE)
            self._picks_for[wanted] = picks
        if not wanted:
            return {}
        blue, yellow = score
        pools: list[float] = []
        for team in self._pool_teams:
            goals = (blue, yellow) if team == "blue" else (yellow, blue)
            pools += self.builder.pool(TEAM_SIGN[team], snap, goals, time_left,
                                       since_restart_s)
        obs = self.builder.build_many(pools, picks)  # a row per agent, in one array
        return {agent: obs[j] for j, agent in enumerate(wanted)}


__all__ = ["AGENTS", "TeamServerState", "check_action", "per_team", "shown"]
