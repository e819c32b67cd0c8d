"""The paper's Section 4, reproduced through the whole stack (slow: about 4 s a profile)."""

import pytest

from ubot_env.section4 import PAPER, run_section4


@pytest.mark.slow
@pytest.mark.parametrize("vision", ["lab", "ssl"])
def test_section4_within_the_papers_figures(vision):
    s = run_section4(vision, tries=20, seed=11).summary()
    assert s["short_reached"] == 20 and s["long_reached"] == 20
    assert s["short_time"] <= PAPER["short_time"]
    assert s["short_heading"] < PAPER["short_heading"]
    assert s["long_time"] <= PAPER["long_time"]
    assert s["long_heading"] < PAPER["long_heading"]
    # Reproduction, not just a bound: no faster than the paper's robot by more than a third.
    assert s["short_time"] > 0.66 * PAPER["short_time"]
    assert s["long_time"] > 0.66 * PAPER["long_time"]
    # One more second on vision alone brings every try closer.
    assert s["wait_improved"] == 1.0 and s["wait_after"] < 0.5 * s["wait_before"]
    assert 0.3 * PAPER["drift"] < s["drift_max"] < 1.5 * PAPER["drift"]
    assert s["kick"] == pytest.approx(PAPER["kick"], rel=0.02)
    assert s["kick_2015"] == pytest.approx(PAPER["kick_2015"], rel=0.02)
    assert s["speed_ratio"] == pytest.approx(PAPER["speed_ratio"], abs=0.08)
    assert s["accel_ratio"] == pytest.approx(PAPER["accel_ratio"], abs=0.08)
