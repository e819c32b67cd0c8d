"""ubot_cli/reproduce_paper.py and ubot_cli/calibrate_paper.py: every bad invocation is one line
naming the option, exit 2, before any protocol run or trial, and nothing is written (issue 19)."""

from __future__ import annotations

import pytest

from tests.cli.cli_helpers import assert_usage_error, run_batch

# (tool, arguments, words the one line must hold); each is one distinct user mistake
BAD_PAPER = [
    ("ubot_cli.reproduce_paper", ["--tries", "0"], ["--tries", "at least 1"]),
    ("ubot_cli.reproduce_paper", ["--sensitivity-tries", "-1"], ["--sensitivity-tries", ">= 0"]),
    ("ubot_cli.reproduce_paper", ["--seed", "x"], ["--seed", "'x'"]),
    ("ubot_cli.reproduce_paper", ["--vision", "lab", "lab"], ["--vision", "lab", "more than once"]),
    ("ubot_cli.reproduce_paper", ["--vision", "xray"], ["--vision", "xray"]),
    ("ubot_cli.reproduce_paper", ["--out", "afile"], ["--out", "not a folder"]),
    ("ubot_cli.calibrate_paper", ["--trials", "0"], ["--trials", "at least 1"]),
    ("ubot_cli.calibrate_paper", ["--workers", "0"], ["--workers", "at least 1"]),
    ("ubot_cli.calibrate_paper", ["--tries", "-5"], ["--tries", "at least 1"]),
    ("ubot_cli.calibrate_paper", ["--seeds", "1,x"], ["--seeds", "1,x"]),
    ("ubot_cli.calibrate_paper", ["--seeds", "1,1"], ["--seeds", "distinct"]),
    ("ubot_cli.calibrate_paper", ["--check-seeds", "5-2"], ["--check-seeds", "5-2"]),
    ("ubot_cli.calibrate_paper", ["--check-seeds", "five"], ["--check-seeds", "five"]),
    ("ubot_cli.calibrate_paper", ["--storage", "nonsense"], ["--storage", "not a database URL"]),
    ("ubot_cli.calibrate_paper", ["--storage", "sqlite:///nodir/c.db"], ["--storage", "nodir"]),
    ("ubot_cli.calibrate_paper", ["--show", "--storage", "sqlite:///none.db"],
     ["--storage", "no database", "none.db"]),
]


def _scratch(folder) -> None:
    (folder / "afile").write_text("a file, not a folder")


@pytest.fixture(scope="module")
def paper_runs(tmp_path_factory):
    return run_batch([m for m, _, _ in BAD_PAPER], [a for _, a, _ in BAD_PAPER],
                     tmp_path_factory.mktemp("paper"), _scratch)


@pytest.mark.parametrize("index", range(len(BAD_PAPER)),
                         ids=[f"{m.split('.')[1]} {' '.join(a)}" for m, a, _ in BAD_PAPER])
def test_paper_tools_refuse_a_mistake_before_any_run(paper_runs, index) -> None:
    run, before = paper_runs[index]
    assert_usage_error(run, *BAD_PAPER[index][2], before=before)
    assert not (run.cwd / "out").exists()
