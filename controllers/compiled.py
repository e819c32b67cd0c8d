"""Compiled copies of the hot modules (mypyc): the same source, the same bits, faster.

The firmware and link modules below run every 2 ms tick of every robot, so a match spends
most of its time in them. ``make native`` (``python -m scripts.build_native``) compiles
them ahead of time with mypyc into ``build/native/``, next to a manifest of their source
hashes. On import, ``controllers`` and ``ubot_env`` put ``build/native/<package>`` first on
their ``__path__`` when that build is current: built for this interpreter, and every
compiled module's source unchanged since. Otherwise everything runs as plain Python, with
the same results (a test checks they agree bit for bit); so does ``UBOT_PURE_PYTHON=1``.

Only an editable checkout has ``build/native``; an installed wheel runs as plain Python.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

# The modules mypyc compiles, all of them or none: they call each other natively.
COMPILED_MODULES = (
    "controllers.kinematics",
    "controllers.pid",
    "controllers.motion",
    "controllers.odometry",
    "controllers.fusion",
    "controllers.scheduler",
    "controllers.ball",
    "controllers.packets",  # the codec; its value classes stay in packet_types
    "controllers.link",
    "controllers.firmware",
    "ubot_env.link",
    "ubot_env.sim_hal",
    "ubot_env.team_server",
    "ubot_env.arena",
)
GROUP = "ubot_native"  # mypyc's shared library: build/native/ubot_native__mypyc.<ext>
ROOT = Path(__file__).resolve().parent.parent  # the checkout holding both packages
NATIVE_DIR = ROOT / "build" / "native"
MANIFEST = NATIVE_DIR / "manifest.json"
PURE_ENV = "UBOT_PURE_PYTHON"  # set (to anything but "" or "0") to ignore the build


def source_path(module: str) -> Path:
    return ROOT.joinpath(*module.split(".")).with_suffix(".py")


def source_digest(module: str) -> str:
    return hashlib.sha256(source_path(module).read_bytes()).hexdigest()


def extension_suffix() -> str:
    """The suffix this interpreter loads extension modules by (cpython-311-x86_64-...)."""
    return importlib.machinery.EXTENSION_SUFFIXES[0]


@dataclass(frozen=True)
class NativeState:
    """Whether the compiled modules are in use, and if not, why not."""

    active: bool
    reason: str  # "compiled (N modules)", or why plain Python runs

    def __str__(self) -> str:
        return self.reason


def _read_manifest() -> dict:
    """The build's manifest; raises OSError or ValueError when missing or unreadable."""
    manifest = json.loads(MANIFEST.read_text())
    if not isinstance(manifest, dict):
        raise ValueError("not a JSON object")
    return manifest


def _check() -> NativeState:
    if os.environ.get(PURE_ENV, "") not in ("", "0"):
        return NativeState(False, f"plain Python ({PURE_ENV} is set)")
    if not MANIFEST.is_file():
        return NativeState(False, "plain Python (no compiled build: run `make native`)")
    try:
        manifest = _read_manifest()
    except (OSError, ValueError) as error:
        return NativeState(False, f"plain Python (unreadable {MANIFEST}: {error})")
    if manifest.get("failed"):
        return NativeState(False, f"plain Python (the compiled build failed: "
                                  f"{manifest['failed']})")
    if manifest.get("extension_suffix") != extension_suffix():
        return NativeState(False, f"plain Python (built for {manifest.get('extension_suffix')},"
                                  f" this interpreter loads {extension_suffix()})")
    modules = manifest.get("modules", {})
    if sorted(modules) != sorted(COMPILED_MODULES):
        return NativeState(False, "plain Python (the build compiled other modules: "
                                  "run `make native`)")
    stale = [m for m in COMPILED_MODULES if modules[m] != source_digest(m)]
    if stale:
        return NativeState(False, f"plain Python (changed since the compiled build: "
                                  f"{', '.join(stale)}; run `make native`)")
    return NativeState(True, f"compiled with mypyc ({len(modules)} modules)")


def is_failed_build_current() -> bool:
    """Whether the last build failed for exactly these sources (so retrying is pointless)."""
    try:
        manifest = _read_manifest()
    except (OSError, ValueError):
        return False
    return bool(manifest.get("failed")) and manifest.get("modules") == {
        m: source_digest(m) for m in COMPILED_MODULES}


_state: NativeState | None = None


def state() -> NativeState:
    """Worked out once per process, the first time either package is imported."""
    global _state
    if _state is None:
        _state = _check()
        if _state.active:
            _load_group()
    return _state


def _load_group() -> None:
    """The compiled modules import mypyc's shared library by its top-level name."""
    name = f"{GROUP}__mypyc"
    if name in sys.modules:
        return
    path = NATIVE_DIR / f"{name}{extension_suffix()}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:  # pragma: no cover - checked by the manifest
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)


def activate(package: str, package_path: list[str]) -> None:
    """Called by a package's ``__init__``: compiled modules first, when the build is current."""
    if state().active:
        compiled_dir = str(NATIVE_DIR / package)
        if compiled_dir not in package_path:
            package_path.insert(0, compiled_dir)
