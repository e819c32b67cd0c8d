"""The kick-off formations: where a team's two robots stand for a kick-off, in its own frame.

The simulated referee puts robots there (``ubot_env.referee.MatchRules``, whose defaults
these are); on a field, the team server drives them there itself when the game controller
says PREPARE_KICKOFF (``fieldlink.game_commands``). Ours: the kicking team's first robot
just behind the ball on the centre spot, the other team outside the centre circle, both
second robots back in their own half.
"""

from __future__ import annotations

from dataclasses import dataclass

from teamserver.team_frame import Pose


@dataclass(frozen=True)
class Formations:
    """Kick-off poses (x m, y m, θ rad; team frame) of robots ``_0`` and ``_1``."""

    kicking_formation: tuple[Pose, Pose] = ((-0.25, 0.0, 0.0), (-1.6, 0.6, 0.0))
    defending_formation: tuple[Pose, Pose] = ((-0.75, 0.0, 0.0), (-1.6, -0.6, 0.0))


KICKOFF = Formations()
