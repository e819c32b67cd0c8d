"""Fixtures for the physics tests."""

import pytest

from ubot_env.world import World


@pytest.fixture
def world1():
    """One default robot at the centre spot facing +x, the ball out of its way."""
    w = World(robots=1)
    w.set_robot_pose(0, 0.0, 0.0, 0.0)
    w.set_ball(0.0, 1.5)
    return w
