"""A tool whose optional extra is not installed says which one in one line, exit 2, before
any work: the explicit checks (``cli.require``) and the catch-all for an import that fails
(``cli.run``, and the console commands' ``cli.run_module``)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from tests.cli.cli_helpers import assert_usage_error, run_tool, snapshot
from ubot_cli import cli

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))

# Hides the named modules from the tool it runs, as an install without their extra would.
HIDE = '''
import sys, importlib.abc
HIDDEN = set(sys.argv.pop(1).split(","))
class Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in HIDDEN:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, Hide())
module = sys.argv.pop(1)
sys.argv[0] = module
from ubot_cli import cli
cli.run_module(module)
'''


def _without(tmp_path: Path, hidden: str, module: str, *args: str):
    (tmp_path / "hide.py").write_text(HIDE)
    before = snapshot(tmp_path)
    run = run_tool("hide", hidden, module, *args, cwd=tmp_path,
                   env={"PYTHONPATH": f"{tmp_path}:{ROOT}"})
    return run, before


def test_every_extras_module_is_what_pyproject_installs_with_that_extra() -> None:
    extras = PYPROJECT["project"]["optional-dependencies"]
    for extra, modules in cli.EXTRAS.items():
        listed = {requirement.split(">")[0].split("<")[0].split("=")[0].split("[")[0].strip()
                  for requirement in extras[extra]}
        for module, distribution in modules.items():
            assert distribution in listed, f"{module} ({distribution}) is not in [{extra}]"


def test_require_names_what_needs_which_extra_and_the_command(monkeypatch) -> None:
    monkeypatch.setattr(cli, "_importable", lambda module: module not in ("stable_baselines3",
                                                                           "imageio_ffmpeg"))
    with pytest.raises(cli.UsageError) as caught:
        cli.require({"stable_baselines3": "--blue trained", "imageio_ffmpeg": "--video m.mp4",
                     "numpy": "the world"})
    assert str(caught.value) == ("--blue trained, --video m.mp4 need the 'render' and 'train' "
                                 "extras: pip install 'ubot-soccer[render,train]'")
    cli.require({"numpy": "the world"})  # installed: nothing to say


def test_an_import_of_an_extras_module_that_fails_is_one_line(capsys) -> None:
    def main(_argv) -> None:
        raise ModuleNotFoundError("No module named 'google'", name="google")

    with pytest.raises(SystemExit) as stop:
        cli.run(main, [])
    assert stop.value.code == 2
    assert capsys.readouterr().err == ("error: protobuf is not installed; it comes with the "
                                       "'field' extra: pip install 'ubot-soccer[field]'\n")

    def other(_argv) -> None:  # not ours to install: a crash, as before
        raise ModuleNotFoundError("No module named 'nosuch'", name="nosuch")

    with pytest.raises(SystemExit) as stop:
        cli.run(other, [])
    assert stop.value.code == 1


def test_the_main_job_without_the_train_and_render_extras_says_so_before_playing(
        tmp_path) -> None:
    run, before = _without(tmp_path, "stable_baselines3,imageio_ffmpeg", "ubot_cli.play",
                           "--headless", "--duration", "5")
    assert_usage_error(run, "--blue trained", "--video out/match.mp4",
                       "pip install 'ubot-soccer[render,train]'", before=before)


def test_a_tool_that_imports_its_extra_at_the_top_says_so_too(tmp_path) -> None:
    run, before = _without(tmp_path, "optuna", "ubot_cli.tune_pid", "--trials", "1")
    assert_usage_error(run, "optuna is not installed", "pip install 'ubot-soccer[tune]'",
                       before=before)


def test_the_calibration_without_pandas_names_the_tune_extra(tmp_path) -> None:
    # its logs are CSV that pandas reads and writes: the tune extra brings it (a wheel with
    # only the tune extra once crashed here on a dev-only dependency)
    run, before = _without(tmp_path, "pandas", "ubot_cli.calibrate", "--help")
    assert_usage_error(run, "pandas is not installed", "pip install 'ubot-soccer[tune]'",
                       before=before)


def test_training_says_so_before_it_starts(tmp_path) -> None:
    run, before = _without(tmp_path, "torch", "ubot_cli.train_strategy", "--total-steps", "8")
    assert_usage_error(run, "training needs", "pip install 'ubot-soccer[train]'",
                       before=before)
