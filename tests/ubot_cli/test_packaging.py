"""What the wheel holds and promises (issue 20, part 2): a console command per user-facing
tool, no top-level ``scripts``, the data files inside the packages, complete metadata. The
wheel itself is built and run in a fresh venv by .ci/run; the slow test here builds it too."""

from __future__ import annotations

import ast
import importlib.util
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from ubot_cli import commands
from ubot_env import shipped

ROOT = Path(__file__).resolve().parents[2]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
PACKAGES = ["agents", "controllers", "fieldlink", "teamserver", "ubot_cli", "ubot_compiled",
            "ubot_env"]


def test_every_command_is_in_pyproject_and_runs_a_tool_function() -> None:
    scripts = PROJECT["scripts"]
    assert set(scripts) == set(commands.COMMANDS)
    for command, (module, function, _what) in commands.COMMANDS.items():
        target = scripts[command]
        assert target.startswith("ubot_cli.commands:"), target
        assert callable(getattr(commands, target.split(":")[1])), target
        source = Path(importlib.util.find_spec(f"ubot_cli.{module}").origin).read_text()
        defined = {n.name for n in ast.parse(source).body if isinstance(n, ast.FunctionDef)}
        assert function in defined, f"{command}: ubot_cli.{module} has no {function}()"
    for tool in ("play", "paper", "train", "evaluate", "tune", "team-server", "sim-field",
                 "bench", "calibrate"):  # the list, at least
        assert f"ubot-{tool}" in scripts


def test_metadata_is_complete() -> None:
    assert PROJECT["license"] == "MIT"
    assert PROJECT["license-files"] == ["LICENSE"] and (ROOT / "LICENSE").is_file()
    assert PROJECT["authors"] and PROJECT["urls"] and PROJECT["readme"] == "README.md"
    versions = {c.rsplit(" :: ", 1)[1] for c in PROJECT["classifiers"]
                if c.startswith("Programming Language :: Python :: 3.")}
    assert versions == {"3.11", "3.12", "3.13"}
    assert not any(c.startswith("License ::") for c in PROJECT["classifiers"])  # SPDX says it


def test_the_data_files_are_package_data_found_with_importlib_resources() -> None:
    from agents.learned import SHIPPED_POLICIES
    from ubot_cli.train_strategy import SHIPPED_CONFIGS

    files = [shipped.TUNED_GAINS, *SHIPPED_POLICIES.values(), *SHIPPED_CONFIGS.values(),
             shipped.shipped_file("fieldlink", "ssl_vision_wrapper.proto")]
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]
    for path in files:
        assert path.is_file(), path
        package = path.relative_to(ROOT).parts[0]
        relative = path.relative_to(ROOT / package)
        assert any(relative.match(pattern) for pattern in data[package]), path
    assert not (ROOT / "configs").exists() and not (ROOT / "docs" / "tuned_gains.json").exists()


def test_no_top_level_scripts_package() -> None:
    found = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "packages"]["find"]["include"]
    assert sorted(p.rstrip("*") for p in found) == PACKAGES
    assert not (ROOT / "scripts").exists()


@pytest.mark.slow
def test_the_wheel_holds_the_packages_and_their_data_and_nothing_else(tmp_path) -> None:
    # (the checkout's build/ folder is a namespace package "build" too: look for the tool's)
    if importlib.util.find_spec("build.__main__") is None:
        pytest.skip("needs the dev extra (build)")
    out = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "build", "--outdir", str(out), str(ROOT)],
                   check=True, capture_output=True, timeout=600, cwd=tmp_path)
    (wheel,) = out.glob("*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {name.split("/")[0] for name in names}
    assert tops == {*PACKAGES, "ubot_soccer-0.1.0.dist-info"}
    for data in ("agents/policies/residual_ppo.zip", "agents/configs/residual_ppo.toml",
                 "ubot_env/data/tuned_gains.json", "fieldlink/ssl_vision_wrapper.proto",
                 "ubot_soccer-0.1.0.dist-info/licenses/LICENSE"):
        assert data in names
    entry_points = zipfile.ZipFile(wheel).read(
        "ubot_soccer-0.1.0.dist-info/entry_points.txt").decode()
    assert all(f"{command} = " in entry_points for command in commands.COMMANDS)
