"""The loader of the mypyc build: compiled copies of the hot modules, used only while current.

The firmware and link modules run every 2 ms tick of every robot, so a match spends most of
its time in them. ``make native`` (``python -m ubot_cli.build_native``, which calls
:mod:`ubot_compiled.build`) compiles them ahead of time with mypyc into ``build/native/``,
next to a manifest. The manifest says which modules of which package it compiled, and the
digest of every file the build depended on: each compiled module's source *and* every
first-party module it imports, directly or through others (a compiled module inlines the
types of what it calls, so an edit there breaks the build as surely as an edit of the
module itself), plus the toolchain (the interpreter's ABI and the mypy that compiled it).

On import, a package calls :func:`activate`, which puts ``build/native/<package>`` first on
its ``__path__`` when the build is current. Otherwise everything runs as plain Python with
the same results (a test checks they agree bit for bit); so does ``UBOT_PURE_PYTHON=1``.
A build that exists but is not used (stale, foreign, failed) says so once per process, as
a :class:`NativeBuildWarning`.

This package uses the standard library only, and names no module of any other package:
what to compile is the builder's list (``ubot_compiled.build.COMPILED_MODULES``), and the
loader trusts the manifest for it. Only a source checkout has ``build/native``; an
installed wheel runs as plain Python, silently.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.metadata
import importlib.util
import json
import os
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

GROUP = "ubot_native"  # mypyc's shared library: build/native/ubot_native__mypyc.<ext>
ROOT = Path(__file__).resolve().parent.parent  # the checkout holding the packages
NATIVE_DIR = ROOT / "build" / "native"
MANIFEST = NATIVE_DIR / "manifest.json"
PURE_ENV = "UBOT_PURE_PYTHON"  # set (to anything but "" or "0") to ignore the build
MANIFEST_FORMAT = 3  # 1: compiled modules' digests only (could go stale unseen); 2: their
# closure, but not the builder (a module added to its list went unseen)
# A source checkout (the packages beside the Makefile that builds them) can make the build;
# an installed wheel cannot, and is never told to.
SOURCE_CHECKOUT = (ROOT / "Makefile").is_file() and (ROOT / "pyproject.toml").is_file()


def _rebuild() -> str:
    """What to do about a build that cannot be used, as this install can do it."""
    return "run `make native`" if SOURCE_CHECKOUT else "an installed package runs as plain Python"


class NativeBuildWarning(RuntimeWarning):
    """A compiled build exists but is not used: plain Python runs (same results, slower)."""


def file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def extension_suffix() -> str:
    """The suffix this interpreter loads extension modules by (cpython-311-x86_64-...)."""
    return importlib.machinery.EXTENSION_SUFFIXES[0]


def toolchain() -> dict[str, str]:
    """What a build is only good for: this interpreter's ABI, and the mypy(c) version."""
    try:
        mypy = importlib.metadata.version("mypy")
    except importlib.metadata.PackageNotFoundError:
        mypy = "not installed"
    return {"extension_suffix": extension_suffix(),
            "cache_tag": str(sys.implementation.cache_tag),
            "python": ".".join(map(str, sys.version_info[:2])),
            "mypy": mypy}


@dataclass(frozen=True)
class NativeState:
    """Whether the compiled modules are in use, and if not, why not."""

    active: bool
    reason: str  # "compiled with mypyc (N modules)", or why plain Python runs
    built: bool = False  # whether a build (or a failed build's record) exists at all
    modules: tuple[str, ...] = ()  # the compiled modules in use

    def __str__(self) -> str:
        return self.reason


def read_manifest(path: Path | None = None) -> dict:
    """The build's manifest; raises OSError or ValueError when missing or unreadable."""
    manifest = json.loads((path or MANIFEST).read_text())
    if not isinstance(manifest, dict):
        raise ValueError("not a JSON object")
    return manifest


def changed_sources(manifest: dict) -> list[str]:
    """The files the build depended on that differ now (or are gone), relative to ROOT."""
    sources = manifest.get("sources")
    if not isinstance(sources, dict) or not sources:
        return ["(the manifest lists no sources)"]
    changed = []
    for relative, digest in sorted(sources.items()):
        path = ROOT / relative
        if not path.is_file() or file_digest(path) != digest:
            changed.append(relative)
    return changed


def _check() -> NativeState:
    if os.environ.get(PURE_ENV, "") not in ("", "0"):
        return NativeState(False, f"plain Python ({PURE_ENV} is set)")
    if not MANIFEST.is_file():
        return NativeState(False, "plain Python (no compiled build: run `make native`)"
                           if SOURCE_CHECKOUT else
                           "plain Python (an installed package: the compiled build is made only "
                           "in a source checkout)")
    try:
        manifest = read_manifest()
    except (OSError, ValueError) as error:
        return NativeState(False, f"plain Python (unreadable {MANIFEST}: {error})", True)
    if manifest.get("format") != MANIFEST_FORMAT:
        return NativeState(False, f"plain Python (a build from an older builder: {_rebuild()})",
                           True)
    if manifest.get("failed"):
        return NativeState(False, f"plain Python (the compiled build failed: "
                                  f"{manifest['failed']})", True)
    built_with, now = manifest.get("toolchain", {}), toolchain()
    different = [f"{key} {built_with.get(key)} -> {value}" for key, value in now.items()
                 if built_with.get(key) != value]
    if different:
        return NativeState(False, f"plain Python (built by another toolchain: "
                                  f"{', '.join(different)}; {_rebuild()})", True)
    changed = changed_sources(manifest)
    if changed:
        shown = ", ".join(changed[:4]) + (f" and {len(changed) - 4} more"
                                          if len(changed) > 4 else "")
        return NativeState(False, f"plain Python (changed since the compiled build: {shown};"
                                  f" {_rebuild()})", True)
    modules = tuple(sorted(manifest.get("modules", {})))
    return NativeState(True, f"compiled with mypyc ({len(modules)} modules)", True, modules)


_state: NativeState | None = None


def state() -> NativeState:
    """Worked out once per process, the first time a package asks."""
    global _state
    if _state is None:
        _state = _check()
        if _state.active:
            _load_group()
        elif _state.built:
            warnings.warn(f"ubot: the compiled build is not used: {_state.reason}",
                          NativeBuildWarning, stacklevel=3)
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
    """Called by a package's ``__init__``, before any compiled module is imported: that
    package's compiled modules first on its path, when the build is current and has some."""
    current = state()
    if not any(m.split(".")[0] == package for m in current.modules):
        return
    compiled_dir = str(NATIVE_DIR / package)
    if compiled_dir not in package_path:
        package_path.insert(0, compiled_dir)
