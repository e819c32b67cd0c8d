"""The team registry: a team policy by name (``make_team``), for the tools and the trainers.

Nothing it registers imports it, so ``agents.team`` (the protocol, the trivial teams and
the match loop) and the teams themselves (``agents.baseline``, ``agents.learned``,
``agents.rllib_team``) form no import circle: each team's module is imported only when a
team of that kind is made.
"""

from __future__ import annotations

import os

from agents.team import SHIPPED_TEAM_FILES, RandomTeam, StillTeam, TeamPolicy

TEAM_NAMES = ("baseline", *SHIPPED_TEAM_FILES, "still", "random")
SELF_PLAY = "self"  # as an opponent (TeamEnv, TrainConfig): the learner plays both teams


def modules_needed(name: str) -> tuple[str, ...]:
    """The optional modules that :func:`make_team` needs for ``name`` (the ``train`` extra's
    for a trained policy, the ``scale`` extra's for an RLlib checkpoint): for a tool to check
    before it starts."""
    if os.path.isfile(os.path.join(name, "rllib_checkpoint.json")):
        return ("ray", "torch")
    if name in SHIPPED_TEAM_FILES or name.endswith(".zip") or "/" in name or os.sep in name:
        return ("stable_baselines3", "torch")
    return ()


def make_team(name: str) -> TeamPolicy:
    """A team policy by name: ``baseline`` (scripted), ``trained`` (the pure learned team
    shipped in ``agents/policies/``: one network, no scripted team inside), ``residual``
    (the shipped PPO correction on top of the baseline), ``still``, ``random``, or the path of a
    trained policy file (an SB3 ``.zip`` saved by ``agents.learned.save_policy``), or an RLlib
    checkpoint folder (``agents.rllib_team.RllibTeam``)."""
    if not isinstance(name, str):
        raise TypeError(f"a team is named by a string (got {type(name).__name__})")
    if os.path.isfile(os.path.join(name, "rllib_checkpoint.json")):  # RLlib's (scale extra)
        from agents.rllib_team import RllibTeam

        return RllibTeam(name)
    if name.endswith(".zip") or "/" in name or os.sep in name:
        from agents.learned import LearnedTeam

        if not os.path.isfile(name):
            raise FileNotFoundError(f"team {name!r}: no policy file there")
        return LearnedTeam(name)
    if name in SHIPPED_TEAM_FILES:
        from agents.learned import SHIPPED_POLICIES, LearnedTeam

        return LearnedTeam(SHIPPED_POLICIES[name])
    if name == "baseline":
        from agents.baseline import BaselineTeam

        return BaselineTeam()
    if name == "still":
        return StillTeam()
    if name == "random":
        return RandomTeam()
    raise ValueError(f"unknown team {name!r}; choose one of {', '.join(TEAM_NAMES)} or give a "
                     f"policy file (.zip)")
