"""The mypyc-compiled hot modules (ubot_compiled): used only when current (every source
they depend on, the interpreter, mypy), and the same match, bit for bit, as plain Python."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import controllers.firmware
import ubot_compiled as compiled
import ubot_env.bluetooth_link
from ubot_compiled import build

ROOT = Path(__file__).resolve().parent.parent

# A seeded match through the whole stack, hashed: every state and observation per step.
MATCH_HASH = """
import hashlib, sys
import numpy as np
from agents.registry import make_team
from agents.team import play_match
import ubot_compiled as compiled
from ubot_env.bluetooth_link import LinkParams
from ubot_env.referee import MatchRules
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
    import agents.baseline

    for module in (controllers.firmware, ubot_env.bluetooth_link, agents.baseline):
        assert module.__file__.endswith(compiled.extension_suffix()), module.__file__
        assert Path(module.__file__).is_relative_to(compiled.NATIVE_DIR)


def _manifest(tmp_path, monkeypatch, **changes) -> dict:
    """A manifest as the builder would write it for the sources now, with ``changes``."""
    manifest = {**build._manifest(), **changes}
    path = tmp_path / "manifest.json"
    path.write_text(json.dumps(manifest))
    monkeypatch.setattr(compiled, "MANIFEST", path)
    monkeypatch.delenv(compiled.PURE_ENV, raising=False)
    return manifest


def test_a_build_is_used_only_when_every_source_it_depends_on_is_unchanged(tmp_path,
                                                                         monkeypatch):
    manifest = _manifest(tmp_path, monkeypatch)
    assert compiled._check().active
    # world.py: not compiled, but arena calls it; build.py: the builder (its module list)
    for changed in ("controllers/pid.py", "ubot_env/world.py", "ubot_env/params.py",
                    "ubot_compiled/build.py"):
        assert changed in manifest["sources"]
        _manifest(tmp_path, monkeypatch, sources={**manifest["sources"], changed: "0" * 64})
        state = compiled._check()
        assert not state.active and changed in state.reason and "make native" in state.reason


def test_the_dependencies_are_every_first_party_module_the_compiled_ones_reach():
    closure = build.dependency_closure()
    for module in build.COMPILED_MODULES:
        assert module in closure
    # Reached through imports of imports: the arena imports the world, which imports params.
    assert {"ubot_env.world", "ubot_env.params", "ubot_env.manufacturing", "controllers",
            "ubot_env"} <= closure.keys()
    # the baseline team is compiled for its decisions; nothing reaches the command lines
    assert {"agents.baseline", "agents.geometry", "agents.team"} <= closure.keys()
    assert not any(name.split(".")[0] in ("numpy", "pymunk", "ubot_cli") for name in closure)


def test_a_build_by_another_toolchain_is_not_used(tmp_path, monkeypatch):
    now = compiled.toolchain()
    for key, other in (("extension_suffix", ".cpython-399-x.so"), ("mypy", "0.1"),
                       ("cache_tag", "cpython-399"), ("python", "3.99")):
        _manifest(tmp_path, monkeypatch, toolchain={**now, key: other})
        state = compiled._check()
        assert not state.active and other in state.reason, key
    _manifest(tmp_path, monkeypatch, format=1)
    assert "older builder" in compiled._check().reason


def test_a_failed_build_says_why_and_is_not_retried_for_the_same_sources(tmp_path, monkeypatch):
    manifest = _manifest(tmp_path, monkeypatch, failed="mypyc build failed: no C compiler")
    state = compiled._check()
    assert not state.active and "no C compiler" in state.reason
    assert build.is_failed_build_current()
    _manifest(tmp_path, monkeypatch, failed="x",
              sources={**manifest["sources"], "ubot_env/world.py": "0" * 64})
    assert not build.is_failed_build_current()
    _manifest(tmp_path, monkeypatch, failed="x", toolchain={**compiled.toolchain(), "mypy": "0"})
    assert not build.is_failed_build_current()


def test_the_environment_variable_forces_plain_python(tmp_path, monkeypatch):
    _manifest(tmp_path, monkeypatch)
    monkeypatch.setenv(compiled.PURE_ENV, "1")
    state = compiled._check()
    assert not state.active and compiled.PURE_ENV in state.reason and not state.built


def test_no_build_at_all_is_plain_python_and_quiet(tmp_path, monkeypatch):
    monkeypatch.setattr(compiled, "MANIFEST", tmp_path / "missing.json")
    monkeypatch.delenv(compiled.PURE_ENV, raising=False)
    state = compiled._check()
    assert not state.active and not state.built and "make native" in state.reason


def test_an_installed_package_is_never_told_to_run_make(tmp_path, monkeypatch):
    """A wheel has no Makefile beside its packages: no build, and no advice to make one."""
    monkeypatch.setattr(compiled, "MANIFEST", tmp_path / "missing.json")
    monkeypatch.setattr(compiled, "SOURCE_CHECKOUT", False)
    monkeypatch.delenv(compiled.PURE_ENV, raising=False)
    state = compiled._check()
    assert not state.active and "installed package" in state.reason
    assert "make" not in state.reason
    _manifest(tmp_path, monkeypatch, toolchain={"python": "2.7"})  # one that cannot be used
    state = compiled._check()
    assert not state.active and "installed package" in state.reason
    assert "make" not in state.reason


STALE_RUN = """
import warnings, json, sys
import ubot_compiled
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as caught:
    import controllers.firmware, ubot_env.bluetooth_link  # both packages ask; one warning
    ubot_compiled.state(); ubot_compiled.state()
print(json.dumps([str(w.message) for w in caught if w.category is
                  ubot_compiled.NativeBuildWarning]))
"""


def test_a_build_that_is_not_used_says_so_once(tmp_path):
    """A copy of the packages with a manifest claiming another source: the import falls
    back to plain Python with one NativeBuildWarning naming the changed file."""
    import shutil
    for package in sorted({m.split(".")[0] for m in build.COMPILED_MODULES} | {"ubot_compiled"}):
        shutil.copytree(ROOT / package, tmp_path / package,
                        ignore=shutil.ignore_patterns("__pycache__"))
    manifest = build._manifest()
    manifest["sources"]["ubot_env/world.py"] = "0" * 64
    (tmp_path / "build" / "native").mkdir(parents=True)
    (tmp_path / "build" / "native" / "manifest.json").write_text(json.dumps(manifest))
    env = {k: v for k, v in os.environ.items() if k != compiled.PURE_ENV}
    run = subprocess.run([sys.executable, "-c", STALE_RUN], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    messages = json.loads(run.stdout)
    assert len(messages) == 1 and "ubot_env/world.py" in messages[0], messages


def test_every_compiled_module_exists_as_source():
    for module in build.COMPILED_MODULES:
        assert build.module_file(module) is not None, module


def test_the_c_extensions_are_sources_of_the_build_and_built_into_it():
    """An edited C source makes the build stale like an edited module; a current build has
    each extension where its package imports it from."""
    sources = build.source_digests()
    for module, source in build.C_EXTENSIONS.items():
        assert (ROOT / source).is_file() and source in sources, source
        package, name = module.rsplit(".", 1)
        assert build.module_file(package) is not None  # beside a package of ours
        if compiled.state().active:
            built = list((compiled.NATIVE_DIR / package.replace(".", "/")).glob(f"{name}.*"))
            assert built, f"{module}: not in the current build"


def test_the_loader_names_no_module_of_any_package():
    """The firmware package must not know the simulator, not even in a string: the list of
    what to compile lives with the builder, and the loader trusts the manifest."""
    for path in sorted((ROOT / "controllers").rglob("*.py")):
        assert "ubot_env" not in path.read_text(encoding="utf-8"), path
    loader = (ROOT / "ubot_compiled" / "__init__.py").read_text(encoding="utf-8")
    assert not any(m in loader for m in build.COMPILED_MODULES)
    assert "controllers." not in loader and "ubot_env." not in loader
