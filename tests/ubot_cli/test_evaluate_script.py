"""ubot_cli/evaluate.py end to end on two short matches (one seed, both colours): the files it
writes, their consistency, the same results on one worker or two, and how it describes the
seeds. The runner itself is tested in tests/agents/test_evaluation_matches.py."""

from __future__ import annotations

import dataclasses
import json

import imageio.v3 as iio
import pytest

from agents.evaluation import EvaluationSummary, MatchRecord, summarise
from agents.evaluation_matches import EvaluationConfig
from ubot_cli import evaluate

SHORT = ["--policy", "baseline", "--opponent", "still", "--matches", "2", "--duration", "3",
         "--seed", "5", "--bootstrap", "1000"]


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("eval_one_worker")
    return evaluate.main([*SHORT, "--workers", "1", "--gif", "--out", str(out)])


def test_evaluate_writes_json_markdown_and_a_gif(one_worker) -> None:
    report = json.loads(open(one_worker["json"]).read())
    assert report == {k: v for k, v in one_worker.items() if k not in ("json", "markdown")}
    markdown = open(one_worker["markdown"]).read()
    assert "**baseline** vs **still**" in markdown and "| either | 2 |" in markdown
    assert "seed 5, played with both colours (baseline blue first)" in markdown
    frames = iio.imread(report["gif"]["path"])
    assert frames.shape[0] == report["gif"]["frames"] == 15  # 3 s at 5 frames per second
    assert frames.shape[-1] == 3


def test_evaluate_json_is_consistent(one_worker) -> None:
    config, matches, summary = one_worker["config"], one_worker["matches"], one_worker["summary"]
    assert config["policy"] == "baseline" and config["opponent"] == "still"
    assert config["duration_s"] == 3.0 and config["workers"] == 1
    assert [(m["index"], m["seed"], m["colour"]) for m in matches] == [(0, 5, "blue"),
                                                                       (1, 5, "yellow")]
    records = [MatchRecord.from_dict(m) for m in matches]
    for played, written in zip(records, matches, strict=True):
        assert played.match_time_s == 3.0
        assert (played.goals_for, played.goals_against, played.result) == (
            written["goals_for"], written["goals_against"], written["result"])
    assert summarise(records, 0.95, 1000, seed=5) == EvaluationSummary.from_dict(summary)
    assert summary["matches"] == 2 == summary["wins"] + summary["draws"] + summary["losses"]
    assert summary["by_colour"]["blue"]["matches"] == summary["by_colour"]["yellow"]["matches"]


def test_two_workers_give_the_same_results_as_one(one_worker, tmp_path) -> None:
    two = evaluate.main([*SHORT, "--workers", "2", "--no-gif", "--out", str(tmp_path)])
    assert two["matches"] == one_worker["matches"]  # rendering the GIF changed nothing either
    assert two["summary"] == one_worker["summary"]
    assert two["gif"] is None and not (tmp_path / evaluate.GIF_NAME).exists()


def test_an_unknown_policy_fails_before_any_match(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as stop:
        evaluate.main(["--policy", "no-such-team", "--matches", "1", "--out", str(tmp_path)])
    assert stop.value.code == 2 and "--policy" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_gif_failure_keeps_every_result(tmp_path, monkeypatch) -> None:
    """The GIF is written in a worker after match 0: when it fails, the matches still count,
    eval.json is written, and only then is the failure raised."""
    real = evaluate.evaluate

    def gif_fails(*args, **kwargs):
        return dataclasses.replace(real(*args, **kwargs), gif_error="first_match.gif: disk full")

    monkeypatch.setattr(evaluate, "evaluate", gif_fails)
    with pytest.raises(RuntimeError, match="disk full"):
        evaluate.main([*SHORT, "--workers", "1", "--no-gif", "--out", str(tmp_path)])
    report = json.loads((tmp_path / "eval.json").read_text())
    assert report["summary"]["matches"] == 2 and len(report["matches"]) == 2


def test_the_runner_keeps_a_match_whose_gif_fails(tmp_path, monkeypatch) -> None:
    from agents import evaluation_matches as match_runner

    def broken(*_args, **_kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(match_runner, "write_video", broken)
    config = EvaluationConfig("baseline", "still", matches=1, duration_s=1.0)
    record, frames, error = match_runner._play_and_render(
        config, 0, match_runner.GifRequest(tmp_path / "m.gif"))
    assert record.match_time_s == 1.0 and frames == 0 and "No space" in error
    with pytest.raises(OSError, match="No space"):
        match_runner.play_evaluation_match(config, 0, match_runner.GifRequest(tmp_path / "m.gif"))


def test_resume_plays_only_the_missing_matches(one_worker, tmp_path, monkeypatch) -> None:
    first = evaluate.main([*SHORT, "--matches", "1", "--workers", "1", "--no-gif",
                           "--out", str(tmp_path)])
    assert first["summary"]["matches"] == 1
    played = []
    real = evaluate.evaluate

    def counting(*args, **kwargs):
        played.append(len(kwargs["done"]))
        return real(*args, **kwargs)

    monkeypatch.setattr(evaluate, "evaluate", counting)
    with pytest.raises(SystemExit):  # the folder holds an evaluation: say how to go on
        evaluate.main([*SHORT, "--workers", "1", "--no-gif", "--out", str(tmp_path)])
    both = evaluate.main([*SHORT, "--workers", "1", "--no-gif", "--out", str(tmp_path),
                          "--resume"])
    assert played == [1]  # match 0 came from matches.jsonl
    assert both["matches"] == one_worker["matches"] and both["summary"] == one_worker["summary"]
    again = evaluate.main([*SHORT, "--workers", "1", "--no-gif", "--out", str(tmp_path),
                           "--overwrite"])
    assert played == [1, 0] and again["matches"] == one_worker["matches"]


@pytest.mark.parametrize("bad", [["--confidence", "1.2"], ["--matches", "0"],
                                 ["--duration", "-3"], ["--workers", "0"], ["--seed", "-1"]])
def test_impossible_options_are_refused(bad, tmp_path, capsys) -> None:
    with pytest.raises(SystemExit):
        evaluate.main(["--policy", "still", "--out", str(tmp_path), *bad])
    assert "error" in capsys.readouterr().err


@pytest.mark.parametrize(("matches", "said"), [
    (200, "seeds 0–99, each played with both colours (ppo blue first)"),
    (2, "seed 0, played with both colours (ppo blue first)"),
    (5, "seeds 0–1, each played with both colours (ppo blue first); "
        "seed 2 once, unpaired (ppo blue)"),
    (1, "seed 0 once, unpaired (ppo blue)"),
])
def test_the_seeds_are_described_in_pairs(matches, said) -> None:
    assert evaluate.describe_seeds(EvaluationConfig("ppo", "baseline", matches), "ppo") == said


def test_seeds_are_described_from_the_first_seed() -> None:
    config = EvaluationConfig("a", "b", matches=20, seed=100)
    assert evaluate.describe_seeds(config, "a").startswith("seeds 100–109,")
