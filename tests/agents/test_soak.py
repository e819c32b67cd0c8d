"""The soak, short: random and baseline play checked every tick and step (``agents.soak``)."""

import pytest

from agents.soak import soak


@pytest.mark.slow
@pytest.mark.parametrize("team", ["random", "baseline"])
def test_a_short_soak_finds_no_fault(team: str) -> None:
    report = soak(team, team, ticks=12_000, duration_s=60.0, seed=100)
    assert report.ok, report.first_violations
    assert report.ticks == 12_000 and report.episodes == 4
    assert report.min_wall_clearance_mm > 0
    assert report.max_ball_penetration_mm < 1000 * 0.0215  # never past the ball's centre
    assert report.commands_per_s == pytest.approx(60, rel=0.01)
    assert report.statuses_per_s == pytest.approx(50, rel=0.01)
    assert report.commands_skipped_busy == report.bad_frames == report.writes_lost == 0
    assert report.memory_growth_per_episode_kib < 16.0
