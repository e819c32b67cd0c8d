"""Exact replays: one seed, one episode, in another process, after ``reset``, from a file."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from agents.baseline import BaselineTeam
from agents.team import RandomTeam, play_match
from ubot_env.recording import EpisodeRecorder, Recording, replay
from ubot_env.referee import MatchRules
from ubot_env.soccer import UbotSoccer2v2

RULES = MatchRules(duration_s=4.0)


def record(seed: int, vision: str = "ssl") -> Recording:
    """Baseline (blue) against random (yellow) for a short match, recorded."""
    recorder = EpisodeRecorder(UbotSoccer2v2(rules=RULES, vision=vision))
    play_match(recorder, BaselineTeam(), RandomTeam(), seed=seed)
    return recorder.recording


def digest(recording: Recording) -> str:
    data = json.dumps(dataclasses.asdict(recording), separators=(",", ":"))
    return hashlib.sha256(data.encode()).hexdigest()


def record_digest(seed: int) -> str:
    return digest(record(seed))


@pytest.fixture(scope="module")
def recording() -> Recording:
    return record(seed=11)


def test_a_recording_holds_every_step_with_its_bytes_and_frames(recording: Recording) -> None:
    steps = recording.steps
    assert len(steps) == 1 + 40 and steps[-1].ended and not steps[0].actions
    assert all(len(s.commands) == 4 and len(s.statuses) == 4 for s in steps)
    middle = steps[1:-1]
    # 60 commands/s, 50 status packets/s per robot, 60 frames/s: per 100 ms step, about
    assert np.mean([len(c) for s in middle for c in s.commands]) == pytest.approx(6, abs=0.2)
    assert np.mean([sum(map(len, st)) / 33 for s in middle for st in s.statuses]) == \
        pytest.approx(5, abs=0.2)
    assert np.mean([len(s.frames) for s in middle]) == pytest.approx(6, abs=0.3)
    assert all(c.startswith("$") and len(c) == 37 for s in steps for r in s.commands for c in r)
    assert set(steps[5].actions) == {"blue_0", "blue_1", "yellow_0", "yellow_1"}


def test_a_saved_recording_replays_to_the_same_states_and_bytes(recording: Recording,
                                                                tmp_path) -> None:
    path = recording.save(tmp_path / "episode.json.gz")
    loaded = Recording.load(path)
    assert digest(loaded) == digest(recording)
    result = replay(path)
    assert result.ok, result.divergence
    assert result.steps == len(recording.steps)


def test_a_tampered_action_is_reported_at_its_step(recording: Recording) -> None:
    tampered = dataclasses.replace(recording, steps=list(recording.steps))
    k = 17
    step = tampered.steps[k]
    action = list(step.actions["yellow_1"])
    action[0] = -0.9 if action[0] > 0 else 0.9  # the target to the other end of the field
    tampered.steps[k] = dataclasses.replace(step, actions={**step.actions, "yellow_1": action})
    result = replay(tampered)
    assert not result.ok
    div = result.divergence
    assert div.step == k and div.what == "commands" and "commands[3]" in div.detail


def test_a_tampered_recorded_frame_is_reported_too(recording: Recording) -> None:
    steps = list(recording.steps)
    frames = [list(f) for f in steps[3].frames]
    frames[0][1] += 1  # capture time
    steps[3] = dataclasses.replace(steps[3], frames=frames)
    result = replay(dataclasses.replace(recording, steps=steps))
    assert result.divergence.step == 3 and result.divergence.what == "frames"


def test_the_same_seed_replays_after_reset_and_another_seed_differs() -> None:
    recorder = EpisodeRecorder(UbotSoccer2v2(rules=RULES, vision="lab"))
    digests = []
    for seed in (4, 4, 5):
        play_match(recorder, BaselineTeam(), RandomTeam(), seed=seed)
        digests.append(digest(recorder.recording))
    assert digests[0] == digests[1] != digests[2]


def test_the_same_seed_gives_the_same_episode_in_separate_processes() -> None:
    spawn = multiprocessing.get_context("spawn")  # a fresh interpreter: no state shared
    with ProcessPoolExecutor(1, mp_context=spawn) as pool:
        there = pool.submit(record_digest, 21)
        here = record_digest(21)
        assert there.result() == here


def test_recording_changes_nothing_the_env_does() -> None:
    plain = UbotSoccer2v2(rules=RULES)
    recorded = EpisodeRecorder(UbotSoccer2v2(rules=RULES))
    obs_plain, _ = plain.reset(seed=2)
    obs_rec, _ = recorded.reset(seed=2)
    rng = np.random.default_rng(0)
    while plain.agents:
        actions = {a: rng.uniform(-1, 1, 6) for a in plain.agents}
        obs_plain = plain.step(actions)[0]
        obs_rec = recorded.step(actions)[0]
        for a in obs_plain:
            np.testing.assert_array_equal(obs_plain[a], obs_rec[a])
        np.testing.assert_array_equal(plain.state(), recorded.state())
    assert not recorded.agents


def test_a_refused_step_records_nothing() -> None:
    recorder = EpisodeRecorder(UbotSoccer2v2(rules=RULES))
    recorder.reset(seed=0)
    with pytest.raises(ValueError, match="blue_0"):
        recorder.step({"blue_0": [np.nan] * 6})
    recorder.step({})
    assert len(recorder.recording.steps) == 2
    assert replay(recorder.recording).ok
