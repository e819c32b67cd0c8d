"""ubot_cli/round_robin.py on three teams and two short matches per pairing: one evaluation
per pairing in its own folder, a cross table whose two halves mirror each other, a resume
that plays nothing again, and the mistakes it refuses before any match."""

from __future__ import annotations

import json

import pytest

from ubot_cli import evaluate, round_robin

SHORT = ["--matches", "2", "--duration", "3", "--seed", "3", "--workers", "1"]
TEAMS = ["baseline", "still", "random"]


@pytest.fixture(scope="module")
def played(tmp_path_factory) -> tuple[dict, object]:
    out = tmp_path_factory.mktemp("round_robin")
    return round_robin.main(["--teams", *TEAMS, *SHORT, "--out", str(out)]), out


def test_every_pairing_is_an_evaluation_of_its_own(played) -> None:
    result, out = played
    pairs = [(p["a"], p["b"]) for p in result["pairings"]]
    assert pairs == [("baseline", "still"), ("baseline", "random"), ("still", "random")]
    for p in result["pairings"]:
        report = json.loads((out / f"{p['a']}_vs_{p['b']}" / "eval.json").read_text())
        assert report["summary"] == p["summary"] and report["summary"]["matches"] == 2
        assert (report["config"]["policy"], report["config"]["opponent"]) == (p["a"], p["b"])
    assert json.loads((out / round_robin.REPORT_NAME).read_text())["pairings"] == \
        result["pairings"]


def test_the_cross_table_mirrors_each_pairing(played) -> None:
    result, out = played
    table = (out / round_robin.TABLE_NAME).read_text()
    assert result["table"] in table and "2 matches of 3 s per pairing" in table
    rows = {line.split("|")[1].strip(" *"): [c.strip() for c in line.split("|")[2:-1]]
            for line in result["table"].splitlines()[2:]}
    assert list(rows) == TEAMS
    for i, a in enumerate(TEAMS):
        assert rows[a][i] == "—"
        for j, b in enumerate(TEAMS):
            if i != j:
                r_ab = float(rows[a][j].split(" %")[0])
                r_ba = float(rows[b][i].split(" %")[0])
                assert r_ab + r_ba == pytest.approx(100.0, abs=0.11)
    baseline_vs_still = result["pairings"][0]["summary"]["score_rate"]
    assert rows["baseline"][1].startswith(f"{100 * baseline_vs_still:.1f} %")


def test_a_resumed_round_robin_plays_nothing_again(played, monkeypatch) -> None:
    result, out = played
    calls = []
    real = evaluate.main

    def spy(argv):
        calls.append(argv)
        return real(argv)

    monkeypatch.setattr(evaluate, "main", spy)
    again = round_robin.main(["--teams", *TEAMS, *SHORT, "--out", str(out), "--resume"])
    assert all("--resume" in argv for argv in calls) and len(calls) == 3
    assert [p["summary"] for p in again["pairings"]] == [p["summary"] for p in result["pairings"]]


@pytest.mark.parametrize("teams, message", [
    (["baseline"], "two teams or more"),
    (["baseline", "baseline"], "twice: baseline"),
])
def test_a_round_robin_needs_distinct_teams(teams, message, tmp_path, capsys) -> None:
    with pytest.raises(SystemExit):
        round_robin.main(["--teams", *teams, *SHORT, "--out", str(tmp_path)])
    assert message in capsys.readouterr().err


def test_a_folder_with_a_round_robin_is_not_overwritten_unasked(played, capsys) -> None:
    _, out = played
    with pytest.raises(SystemExit):
        round_robin.main(["--teams", *TEAMS, *SHORT, "--out", str(out)])
    assert "holds a round robin already" in capsys.readouterr().err


def test_team_labels_are_short() -> None:
    assert round_robin.team_label("agents/policies/pure_ppo.zip") == "pure_ppo"
    assert round_robin.team_label("out/rllib/run1") == "run1"
    assert round_robin.team_label("trained") == "trained"
