"""The field's lines as a team server knows them: sizes in m, SSL 2013 by default.

A team server learns them from SSL-Vision's geometry packets on a real field
(``fieldlink.ssl_vision``) or from the simulated world, whose ``ubot_env.params.FieldParams``
is this class with the walls' physics added.
"""

from __future__ import annotations

from dataclasses import dataclass

from controllers.param_checks import require, require_non_negative, require_positive


@dataclass(frozen=True)
class FieldLayout:
    """The SSL 2013 single-size field (SSL rules 2013; as in ssl-sim's FIELD_2014_SINGLE).

    World frame: origin at the centre spot, x along the length, y across, both
    goals on the x axis. Walls enclose the playing area, the boundary and the
    referee walking area; each goal is a box behind its goal line.
    """

    length: float = 6.05  # m; playing area between goal lines, SSL 2013
    width: float = 4.05  # m; playing area between touch lines, SSL 2013
    boundary_width: float = 0.25  # m; run-off between the field lines and the boundary, SSL 2013
    referee_width: float = 0.425  # m; referee walking area inside the walls, SSL 2013
    goal_width: float = 0.70  # m; inner width between the posts, SSL 2013
    goal_depth: float = 0.18  # m; inner depth from goal line to the back wall, SSL 2013
    goal_wall_thickness: float = 0.02  # m; goal side and back walls, SSL 2013
    centre_circle_radius: float = 0.50  # m; SSL 2013

    def __post_init__(self) -> None:
        require_positive(self, "length", "width", "goal_width", "goal_depth",
                         "goal_wall_thickness", "centre_circle_radius")
        require_non_negative(self, "boundary_width", "referee_width")
        require(self, "goal_width", self.goal_width < self.width, "must be narrower than the field")
        require(
            self, "goal_depth", self.goal_depth + self.goal_wall_thickness
            <= self.boundary_width + self.referee_width,
            "plus the goal wall must fit between the goal line and the wall",
        )

    @property
    def half_length(self) -> float:
        return self.length / 2

    @property
    def half_width(self) -> float:
        return self.width / 2

    @property
    def wall_half_length(self) -> float:
        """Distance from the centre to the inner face of the end walls, m."""
        return self.half_length + self.boundary_width + self.referee_width

    @property
    def wall_half_width(self) -> float:
        """Distance from the centre to the inner face of the side walls, m."""
        return self.half_width + self.boundary_width + self.referee_width
