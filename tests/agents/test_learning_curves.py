"""Learning curves from run folders: read in order, the clone at 0, bad folders named, the
figure and the table written by ubot_cli.plot_learning."""

from __future__ import annotations

import json
import zipfile

import imageio.v3 as iio
import pytest

from agents.learning_curves import curve_table, read_curve
from ubot_cli import plot_learning


def _run(folder, rates, clone=None, opponent="baseline"):
    folder.mkdir(parents=True)
    rows = [{"step": 250_000 * (k + 1), "opponent": opponent, "score_rate": r, "win_rate": r,
             "goals_for": 1.0, "goals_against": 1.0, "score_interval": [r / 2, (1 + r) / 2],
             "wall_s": 100.0 * (k + 1)} for k, r in enumerate(rates)]
    (folder / "evaluations.json").write_text(json.dumps(rows[::-1]))  # order must not matter
    if clone is not None:
        (folder / "imitation.json").write_text(json.dumps({"rounds": [
            {"round": 0, "evaluation": {"score_rate": 0.0, "score_interval": [0.0, 0.1]}},
            {"round": 1, "evaluation": {"score_rate": clone, "score_interval": [0.0, 0.3]}}]}))
    return folder


def test_a_curve_is_read_in_order_with_its_clone(tmp_path) -> None:
    curve = read_curve(_run(tmp_path / "s1", [0.2, 0.4, 0.3], clone=0.075))
    assert [p.decisions for p in curve.points] == [250_000, 500_000, 750_000]
    assert [p.score_rate for p in curve.points] == [0.2, 0.4, 0.3]
    assert curve.clone.score_rate == 0.075 and curve.clone.decisions == 0
    assert curve.label == "s1" and curve.opponent == "baseline"
    table = curve_table([curve])
    assert "| s1 | baseline | 7.5 % (0–30) | 3 | 30.0 % (15–65) at 750,000 | " \
           "40.0 % (20–70) at 500,000 |" in table


def test_a_run_that_went_on_from_a_checkpoint_continues_its_count(tmp_path) -> None:
    checkpoint = tmp_path / "policies" / "wip.zip"
    checkpoint.parent.mkdir()
    with zipfile.ZipFile(checkpoint, "w") as archive:  # what SB3 writes, as far as read
        archive.writestr("data", json.dumps({"num_timesteps": 1_750_000}))
    runs = tmp_path / "out" / "train"
    went_on = _run(runs / "cont", [0.35, 0.6])
    (went_on / "config.json").write_text(json.dumps({"start_from": "policies/wip.zip"}))
    curve = read_curve(went_on)  # the path as given to the training, from a parent folder
    assert curve.start == 1_750_000
    assert [p.decisions for p in curve.points] == [2_000_000, 2_250_000]
    clone_start = _run(runs / "from_clone", [0.1])
    with zipfile.ZipFile(tmp_path / "policies" / "clone.zip", "w") as archive:
        archive.writestr("data", json.dumps({"num_timesteps": 0}))
    (clone_start / "config.json").write_text(json.dumps({"start_from": "policies/clone.zip"}))
    assert read_curve(clone_start).points[0].decisions == 250_000
    (clone_start / "config.json").write_text(json.dumps({"start_from": "policies/gone.zip"}))
    assert read_curve(clone_start).start == 0


def test_a_folder_without_evaluations_is_named(tmp_path) -> None:
    with pytest.raises(ValueError, match="no evaluations.json"):
        read_curve(tmp_path)
    (tmp_path / "evaluations.json").write_text('[{"step": 1}]')
    with pytest.raises(ValueError, match="not an evaluation history"):
        read_curve(tmp_path)


def test_the_tool_draws_one_line_per_run_and_writes_the_table(tmp_path) -> None:
    runs = [_run(tmp_path / f"s{k}", [0.1 * k, 0.2 * k], clone=0.05 if k == 1 else None)
            for k in (1, 2, 3)]
    out = tmp_path / "fig" / "curves.png"
    result = plot_learning.main([*map(str, runs), "--labels", "a", "b", "c", "--out", str(out)])
    image = iio.imread(out)
    assert image.ndim == 3 and image.shape[0] > 300
    assert out.with_suffix(".md").read_text() == result["table"]
    assert [c.label for c in result["curves"]] == ["a", "b", "c"]


def test_the_tool_wants_one_label_per_run(tmp_path, capsys) -> None:
    run = _run(tmp_path / "s1", [0.5])
    with pytest.raises(SystemExit):
        plot_learning.main([str(run), "--labels", "a", "b", "--out", str(tmp_path / "x.png")])
    assert "one per run" in capsys.readouterr().err
