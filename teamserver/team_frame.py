"""The two teams and their frames: each team sees the field turned so that it attacks +x.

Blue attacks +x in the world frame, so its frame is the world's; yellow's frame is the world
turned by π about the centre spot (a rotation, not a reflection: the omni-wheel layout has a
handedness). Policies, observations and commands live in the team frame; packets, vision and
the world in the world frame.
"""

from __future__ import annotations

import math
from typing import Final

# math functions without a mypyc primitive, bound once: compiled, math.<name>(...) looks
# the name up in the module at every call, a third of the call's cost.
_remainder: Final = math.remainder

TEAMS = ("blue", "yellow")
TEAM_SIGN = {"blue": 1.0, "yellow": -1.0}  # world = sign · team frame (a turn by π)
Pose = tuple[float, float, float]


def to_team_frame(team: str, x: float, y: float, theta: float) -> Pose:
    """A world pose in ``team``'s frame (it attacks +x there)."""
    if team == "blue":
        return x, y, theta
    return -x, -y, _remainder(theta + math.pi, 2 * math.pi)


def from_team_frame(team: str, x: float, y: float, theta: float) -> Pose:
    """A pose in ``team``'s frame back in the world frame (the turn by π is its own inverse)."""
    return to_team_frame(team, x, y, theta)


def other_team(team: str) -> str:
    return "yellow" if team == "blue" else "blue"
