"""Team policies: the brains of one team, and a match between two of them.

A :class:`TeamPolicy` is what a team server runs: each decision it gets the
observations of its own two agents (``UbotSoccer2v2``'s vectors, team frame)
and returns their actions. It sees nothing else. :func:`play_match` runs
one match of two policies on an env and returns the result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from teamserver.observation import ActionCodec
from ubot_env.params import BallParams, FieldParams, RobotParams
from ubot_env.referee import TEAMS
from ubot_env.soccer import UbotSoccer2v2

Observations = dict[str, np.ndarray]
Actions = dict[str, np.ndarray]


@dataclass(frozen=True)
class TeamSpec:
    """What a team policy may know about the match it plays in (no state, only rules)."""

    team: str  # "blue" or "yellow"
    agents: tuple[str, str]  # e.g. ("blue_0", "blue_1")
    codec: ActionCodec  # how actions are read (absolute or relative targets)
    field: FieldParams
    decision_s: float  # s between decisions
    robots: tuple[RobotParams, RobotParams] = (RobotParams(), RobotParams())  # its own two
    ball: BallParams = BallParams()

    @classmethod
    def of(cls, env: UbotSoccer2v2, team: str) -> TeamSpec:
        if team not in TEAMS:
            raise ValueError(f"team must be one of {TEAMS} (got {team!r})")
        world = env.arena.world
        first = TEAMS.index(team) * 2
        return cls(team, (f"{team}_0", f"{team}_1"), env.codec_of(team), env.field,
                   env.decision_ms / 1000.0,
                   (world.robot_params[first], world.robot_params[first + 1]),
                   world.params.ball)


# The trained teams that ship as policy files in agents/policies/, by name (make_team's;
# agents.learned.SHIPPED_POLICIES has the files where they are installed).
SHIPPED_TEAM_FILES = {"trained": "policies/pure_ppo.zip", "residual": "policies/residual_ppo.zip"}


def stated_codec(team: object) -> tuple[bool, float] | None:
    """How ``team``'s policy file says its actions are read, (relative targets?, their reach
    in m), or None where it says nothing (a scripted team)."""
    info = getattr(team, "info", None)
    if not isinstance(info, dict) or "relative_targets" not in info:
        return None
    if not info["relative_targets"]:
        return False, 1.0
    return True, float(info.get("relative_reach") or 1.0)


def codec_wish(team: object) -> tuple[bool, float]:
    """How ``team`` wants its actions read: (relative targets?, their reach in m). A learned
    policy says so in its file's ``info``; a scripted team reads absolute targets (its
    own commands are absolute: an offset would only clip them)."""
    return stated_codec(team) or (False, 1.0)


@runtime_checkable
class TeamPolicy(Protocol):
    """Observations of one team's agents in, their actions out."""

    def reset(self, spec: TeamSpec, seed: int | None = None) -> None:
        """A new match begins; ``spec`` says which team this policy plays."""
        ...

    def act(self, observations: Observations) -> Actions:
        """Actions for the agents in ``observations`` (an agent left out holds its target)."""
        ...


class StillTeam:
    """Sends nothing: the robots hold where the referee put them."""

    def reset(self, spec: TeamSpec, seed: int | None = None) -> None:
        self.spec = spec

    def act(self, observations: Observations) -> Actions:
        return {}


class RandomTeam:
    """Uniformly random actions from its own seeded generator."""

    def reset(self, spec: TeamSpec, seed: int | None = None) -> None:
        self.spec = spec
        self.rng = np.random.default_rng(seed)

    def act(self, observations: Observations) -> Actions:
        return {agent: self.rng.uniform(-1.0, 1.0, 6).astype(np.float32)
                for agent in observations}


@dataclass
class MatchResult:
    """The outcome of one match, from blue's side unless asked otherwise."""

    seed: int | None
    score: tuple[int, int]  # (blue, yellow)
    match_time_s: float
    events: list = field(default_factory=list)

    @property
    def winner(self) -> str | None:
        blue, yellow = self.score
        return "blue" if blue > yellow else "yellow" if yellow > blue else None

    def goals_for(self, team: str) -> int:
        return self.score[0] if team == "blue" else self.score[1]

    def goals_against(self, team: str) -> int:
        return self.score[1] if team == "blue" else self.score[0]


def play_match(env: UbotSoccer2v2, blue: TeamPolicy, yellow: TeamPolicy, seed: int | None = None,
               on_step: Callable[[UbotSoccer2v2, dict], None] | None = None) -> MatchResult:
    """Play one match to its end; ``on_step(env, infos)`` runs after every step (rendering,
    a live score). A team whose policy file says how its actions are read (a learned
    policy's ``info``: relative or absolute targets) has them read so in this match."""
    policies = {"blue": blue, "yellow": yellow}
    for team, policy in policies.items():
        stated = stated_codec(policy)
        if stated is not None:
            env.set_codec(team, *stated)
    observations, infos = env.reset(seed=seed)
    for k, (team, policy) in enumerate(policies.items()):
        policy.reset(TeamSpec.of(env, team), None if seed is None else seed * 2 + k)
    events: list = list(infos["blue_0"]["events"])
    while env.agents:
        actions: Actions = {}
        for team, policy in policies.items():
            mine = {a: o for a, o in observations.items() if a.startswith(team)}
            chosen = policy.act(mine)
            strays = set(chosen) - set(mine)
            if strays:
                raise ValueError(f"{type(policy).__name__} playing {team} returned actions for "
                                 f"agents not its own: {sorted(strays)}")
            actions.update(chosen)
        observations, _, _, _, infos = env.step(actions)
        events += infos["blue_0"]["events"]
        if on_step is not None:
            on_step(env, infos)
    return MatchResult(seed, env.score, infos["blue_0"]["match_time_s"], events)
