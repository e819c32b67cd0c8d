"""ubot_cli/tune_pid.py: every bad invocation is one line naming the option, exit 2, before any
trial (or, on a robot, before its port is opened), and nothing is written (issue 19)."""

from __future__ import annotations

import pytest

from tests.cli.cli_helpers import assert_usage_error, run_batch, snapshot

# (arguments, words the one line must hold); each is one distinct user mistake
BAD_TUNE = [
    (["--workers", "0"], ["--workers", "at least 1"]),
    (["--trials", "0"], ["--trials", "at least 1"]),
    (["--seeds", "-3"], ["--seeds", "at least 1"]),
    (["--vision", "xray"], ["--vision", "xray"]),
    (["--storage", "nonsense"], ["--storage", "not a database URL"]),
    (["--storage", "foo://host/db"], ["--storage", "'foo'"]),
    (["--storage", "sqlite:///nodir/study.db"], ["--storage", "nodir", "does not exist"]),
    (["--storage", "sqlite://"], ["--storage", "in-memory"]),
    (["--storage", "sqlite:///afolder"], ["--storage", "is a folder"]),
    (["--storage", "sqlite:///afile"], ["--storage", "not an SQLite database"]),
    (["--storage", "postgresql://u:secret@host/db"], ["--storage", "u:***@host"]),
    (["--out", "afile"], ["--out", "not a folder"]),
    (["--gains-out", "gains.txt"], ["--gains-out", ".json"]),
    (["--port", "/dev/null", "--loops", "w1,zz"], ["--loops", "zz"]),
    (["--port", "/dev/null", "--vision-id", "green:1"], ["--vision-id", "green"]),
    (["--port", "/dev/null", "--apply", "missing.json"], ["--apply", "missing.json"]),
]


def _scratch(folder) -> None:
    (folder / "afile").write_text("a file, not a folder nor a database")
    (folder / "afolder").mkdir()


@pytest.fixture(scope="module")
def tune_runs(tmp_path_factory):
    return run_batch("ubot_cli.tune_pid", [args for args, _ in BAD_TUNE],
                     tmp_path_factory.mktemp("tune"), _scratch)


@pytest.mark.parametrize("index", range(len(BAD_TUNE)),
                         ids=[" ".join(args) for args, _ in BAD_TUNE])
def test_tune_pid_refuses_a_mistake_before_any_trial(tune_runs, index) -> None:
    run, before = tune_runs[index]
    assert_usage_error(run, *BAD_TUNE[index][1], before=before)
    assert "secret" not in run.stderr
    assert not (run.cwd / "out").exists()


def test_tune_pid_refuses_to_join_a_study_that_searches_something_else(tool, tmp_path) -> None:
    import optuna

    from ubot_env.tuning.search import SearchSetup

    url = f"sqlite:///{tmp_path / 'study.db'}"
    study = optuna.create_study(storage=url, study_name="shared")
    study.set_user_attr("setup", SearchSetup("wheel", "lab", (0, 1, 2), False, True).to_attrs())
    del study
    before = snapshot(tmp_path)
    run = tool("ubot_cli.tune_pid", "--storage", url, "--study", "shared", "--mode", "position")
    assert_usage_error(run, "--study", "'shared'", before=before)
