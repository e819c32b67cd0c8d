"""Compile the hot modules with mypyc into build/native, with a manifest the loader trusts.

``python -m ubot_cli.build_native`` is the command; this is the work. The build runs in a
scratch folder under ``build/`` (mypyc's C files, its ``ops.txt``, setuptools' objects and
mypy's cache all stay there) and replaces ``build/native`` only when it is whole; the
scratch folder is removed either way, and ``make clean`` removes ``build/``.

The manifest records the digest of every file the build depended on: the compiled
modules and, transitively, every first-party module they import (see
:func:`dependency_closure`), plus the toolchain (:func:`ubot_compiled.toolchain`).
"""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import ubot_compiled as loader

# The modules mypyc compiles, all of them or none: they call each other natively.
COMPILED_MODULES = (
    "controllers.kinematics",
    "controllers.pid",
    "controllers.motion",
    "controllers.odometry",
    "controllers.fusion",
    "controllers.scheduler",
    "controllers.ball",
    "controllers.packet_types",  # the packets' values: built by every decode, read by name
    "controllers.packets",  # the codec
    "controllers.link",
    "controllers.tuning",  # online tuning: its replies ride on every status packet
    "controllers.hal",  # NativeHal: the firmware's calls to the simulator's HAL, native
    "controllers.firmware",
    "ubot_env.random_draws",  # the links' jitter: one draw per radio write
    "ubot_env.bluetooth_link",
    "ubot_env.plant_port",  # the HAL's reads and writes of the plant's arrays, the plant's step
    "ubot_env.vision",  # the camera: a frame captured and delivered every 17 ms
    "ubot_env.sim_hal",
    "teamserver.team_frame",  # the turn into a team's frame: every command, both teams
    "teamserver.records",  # the base of the records below: built natively
    "teamserver.ball_intent",  # BallIntent: one built at every change of the ball handling
    "teamserver.vision",  # VisionFrame: a frame captured every 17 ms
    "teamserver.client",
    "teamserver.observation",  # the vision tracks and the observation rows, every step
    "teamserver.state",
    "ubot_env.arena",
    "ubot_env.reward_sums",  # the reward's terms, added at every tick
    "agents.geometry",  # the baseline team's decisions: the opponent of every training match
    "agents.baseline",
)

# C extensions built beside them: module -> its source. Each is optional to the module that
# imports it (that module runs without it, to the same results).
C_EXTENSIONS = {
    "ubot_env.bitgen_calls": "ubot_env/bitgen_calls.c",  # numpy bit-generator calls, direct
}

# mypy options for the compile: the imported libraries (numpy, pymunk) are typed as far as
# their stubs go; the modules not compiled are read, not checked.
MYPY_FLAGS = ("--ignore-missing-imports", "--follow-imports=silent")

_SETUP = """
import sys
import numpy
from setuptools import Extension, setup
from mypyc.build import mypycify

flags, paths, target = {flags!r}, {paths!r}, sys.argv[3]
c_extensions = [Extension(name, [source], include_dirs=[numpy.get_include()])
                for name, source in {c_extensions!r}.items()]
setup(name={group!r}, ext_modules=mypycify([*flags, *paths], group_name={group!r},
                                           opt_level="3", target_dir=target) + c_extensions,
      script_args=["build_ext", "--build-lib", sys.argv[1], "--build-temp", sys.argv[2]])
"""


def module_file(module: str, root: Path = loader.ROOT) -> Path | None:
    """The first-party source file of ``module`` under ``root``, or None (not ours)."""
    base = root.joinpath(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _imported(path: Path, module: str) -> set[str]:
    """Every module name ``path`` (module ``module``) imports, resolved, with the packages
    on the way (importing ``a.b.c`` runs ``a`` and ``a.b`` too)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)  # maybe modules
    with_parents = set()
    for name in names:
        parts = name.split(".")
        with_parents.update(".".join(parts[:k]) for k in range(1, len(parts) + 1))
    return with_parents


def dependency_closure(modules: tuple[str, ...] = COMPILED_MODULES,
                       root: Path = loader.ROOT) -> dict[str, Path]:
    """Every first-party module the ``modules`` need, themselves included: name -> file."""
    found: dict[str, Path] = {}
    todo = [name for m in modules for name in _imported_parents(m)]
    while todo:
        name = todo.pop()
        if name in found:
            continue
        path = module_file(name, root)
        if path is None:
            continue  # the standard library, a third-party package, or a class name
        found[name] = path
        todo.extend(_imported(path, name) - found.keys())
    return found


def _imported_parents(module: str) -> list[str]:
    parts = module.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts) + 1)]


def source_digests(root: Path = loader.ROOT) -> dict[str, str]:
    """Each file the build depends on (relative to ``root``) and its digest: the compiled
    modules' closure, the C extensions' sources, and this file, whose lists and flags say
    what the build is."""
    files = (set(dependency_closure(root=root).values()) | {root / "ubot_compiled" / "build.py"}
             | {root / source for source in C_EXTENSIONS.values()})
    return {str(path.relative_to(root)): loader.file_digest(path)
            for path in sorted(files)}


def module_digests(root: Path = loader.ROOT) -> dict[str, str]:
    return {m: loader.file_digest(module_file(m, root) or root / "missing")
            for m in COMPILED_MODULES}


def _manifest(**extra: object) -> dict:
    return {"format": loader.MANIFEST_FORMAT, "toolchain": loader.toolchain(),
            "python_version": sys.version.split()[0], "modules": module_digests(),
            "sources": source_digests(), **extra}


def build(out: Path = loader.NATIVE_DIR, verbose: bool = False) -> float:
    """Compile COMPILED_MODULES into ``out``; seconds taken. Raises RuntimeError on failure."""
    root = loader.ROOT
    paths = [str((module_file(m) or Path(m)).relative_to(root)) for m in COMPILED_MODULES]
    before = _manifest()
    start = time.perf_counter()
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="native-", dir=out.parent) as scratch:
        lib, temp, target = (Path(scratch) / name for name in ("lib", "temp", "c"))
        script = Path(scratch) / "setup_native.py"
        script.write_text(_SETUP.format(flags=MYPY_FLAGS + ("--cache-dir",
                                                            str(Path(scratch) / "mypy")),
                                        paths=paths, group=loader.GROUP,
                                        c_extensions=C_EXTENSIONS))
        env = {**os.environ, "MYPY_CACHE_DIR": str(Path(scratch) / "mypy")}
        run = subprocess.run([sys.executable, str(script), str(lib), str(temp), str(target)],
                             cwd=root, capture_output=not verbose, text=True, env=env)
        if run.returncode:
            tail = "" if verbose else (run.stdout + run.stderr).strip().splitlines()[-20:]
            raise RuntimeError("mypyc build failed:\n" + "\n".join(tail))
        manifest = _manifest()
        if manifest["sources"] != before["sources"]:  # edited under the compiler
            raise RuntimeError("sources changed during the build: run it again")
        (lib / loader.MANIFEST.name).write_text(json.dumps(manifest, indent=1) + "\n")
        if out.exists():
            shutil.rmtree(out)
        lib.rename(out)
    return time.perf_counter() - start


def record_failure(reason: str, out: Path = loader.NATIVE_DIR) -> None:
    """A manifest that says why, for these sources and this toolchain: ``--if-stale`` won't
    retry until they change (a machine without a C compiler would otherwise try at every
    ``make``)."""
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    (out / loader.MANIFEST.name).write_text(json.dumps(_manifest(failed=reason), indent=1)
                                            + "\n")


def is_failed_build_current() -> bool:
    """Whether the last build failed for exactly these sources and this toolchain (so
    retrying is pointless)."""
    try:
        manifest = loader.read_manifest()
    except (OSError, ValueError):
        return False
    return (bool(manifest.get("failed")) and manifest.get("format") == loader.MANIFEST_FORMAT
            and manifest.get("toolchain") == loader.toolchain()
            and not loader.changed_sources(manifest))
