"""The mypyc-compiled hot modules (controllers/compiled.py): used only when current, and
the same match, bit for bit, as plain Python."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import controllers.firmware
import ubot_env.link
from controllers import compiled

ROOT = Path(__file__).resolve().parent.parent

# A seeded match through the whole stack, hashed: every state and observation per step.
MATCH_HASH = """
import hashlib, sys
import numpy as np
from agents.team import make_team, play_match
from controllers import compiled
from ubot_env.link import LinkParams
from ubot_env.match import MatchRules
from ubot_env.soccer import UbotSoccer2v2

digest = hashlib.sha256()
for blue, yellow, seed in (("baseline", "baseline", 3), ("random", "baseline", 4)):
    env = UbotSoccer2v2(rules=MatchRules(duration_s=15.0),
                        link=LinkParams(loss=0.05, corruption=0.001, jitter_ms=5))
    play_match(env, make_team(blue), make_team(yellow), seed=seed,
               on_step=lambda env, infos: digest.update(env.state().tobytes()))
    digest.update(repr((env.score, [fw.counters for fw in env.arena.firmwares])).encode())
print(compiled.state().active, digest.hexdigest())
"""


def _match_hash(pure: bool) -> tuple[bool, str]:
    env = {**os.environ, compiled.PURE_ENV: "1" if pure else ""}
    run = subprocess.run([sys.executable, "-c", MATCH_HASH], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    active, digest = run.stdout.split()
    return active == "True", digest


def _need_compiled() -> None:
    if not compiled.state().active:
        pytest.skip(f"needs the compiled build, and here: {compiled.state()}")


def test_compiled_and_plain_python_play_the_same_matches_bit_for_bit():
    _need_compiled()
    assert _match_hash(pure=False) == (True, _match_hash(pure=True)[1])
    assert _match_hash(pure=True)[0] is False


def test_a_current_build_is_the_one_in_use():
    _need_compiled()
    for module in (controllers.firmware, ubot_env.link):
        assert module.__file__.endswith(compiled.extension_suffix()), module.__file__
        assert Path(module.__file__).is_relative_to(compiled.NATIVE_DIR)


def _manifest(tmp_path, monkeypatch, content) -> None:
    path = tmp_path / "manifest.json"
    path.write_text(json.dumps(content))
    monkeypatch.setattr(compiled, "MANIFEST", path)
    monkeypatch.delenv(compiled.PURE_ENV, raising=False)


def _current_digests() -> dict[str, str]:
    return {m: compiled.source_digest(m) for m in compiled.COMPILED_MODULES}


def test_a_build_is_used_only_when_every_source_is_unchanged(tmp_path, monkeypatch):
    suffix = compiled.extension_suffix()
    _manifest(tmp_path, monkeypatch, {"extension_suffix": suffix,
                                      "modules": _current_digests()})
    assert compiled._check().active
    stale = {**_current_digests(), "controllers.pid": "0" * 64}
    _manifest(tmp_path, monkeypatch, {"extension_suffix": suffix, "modules": stale})
    state = compiled._check()
    assert not state.active and "controllers.pid" in state.reason and "make native" in state.reason


def test_a_build_for_another_interpreter_or_module_list_is_not_used(tmp_path, monkeypatch):
    _manifest(tmp_path, monkeypatch, {"extension_suffix": ".cpython-399-x.so",
                                      "modules": _current_digests()})
    assert "cpython-399" in compiled._check().reason
    fewer = dict(list(_current_digests().items())[1:])
    _manifest(tmp_path, monkeypatch, {"extension_suffix": compiled.extension_suffix(),
                                      "modules": fewer})
    assert not compiled._check().active


def test_a_failed_build_says_why_and_is_not_retried_for_the_same_sources(tmp_path, monkeypatch):
    _manifest(tmp_path, monkeypatch, {"failed": "mypyc build failed: no C compiler",
                                      "modules": _current_digests()})
    state = compiled._check()
    assert not state.active and "no C compiler" in state.reason
    assert compiled.is_failed_build_current()
    _manifest(tmp_path, monkeypatch, {"failed": "x", "modules": {}})
    assert not compiled.is_failed_build_current()


def test_the_environment_variable_forces_plain_python(tmp_path, monkeypatch):
    _manifest(tmp_path, monkeypatch, {"extension_suffix": compiled.extension_suffix(),
                                      "modules": _current_digests()})
    monkeypatch.setenv(compiled.PURE_ENV, "1")
    state = compiled._check()
    assert not state.active and compiled.PURE_ENV in state.reason


def test_no_build_at_all_is_plain_python_and_says_how_to_build(tmp_path, monkeypatch):
    monkeypatch.setattr(compiled, "MANIFEST", tmp_path / "missing.json")
    monkeypatch.delenv(compiled.PURE_ENV, raising=False)
    assert "make native" in compiled._check().reason


def test_every_compiled_module_exists_as_source():
    for module in compiled.COMPILED_MODULES:
        assert compiled.source_path(module).is_file(), module
