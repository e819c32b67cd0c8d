"""What every command-line tool here does with a user's mistake, an interrupt and a crash.

A user mistake (a bad option, a value out of range, an output that cannot be written, a
file that is not what it should be) is one line on stderr, ``error: …`` naming the option,
and exit status 2, before any match, trial or training step runs. ``--debug`` shows the
traceback instead. Ctrl-C (SIGINT) and SIGTERM end a tool with status 130 or 143 after its
own clean-up has run (``finally`` blocks, context managers): see :func:`run`.

    parser = cli.ArgumentParser(description=...)
    parser.add_argument("--trials", type=cli.positive_int, default=50)
    args = parser.parse_args(argv)
    cli.check_output_file(parser, "--video", args.video, suffixes=(".mp4", ".gif"))

    if __name__ == "__main__":
        cli.run(main)

Inside ``main``, ``parser.error(msg)`` or ``raise cli.UsageError(msg)`` reports a mistake;
a :class:`controllers.param_checks.ParameterError` (a config value that failed its check) is a user
mistake too when it escapes ``main``.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import signal
import sys
import traceback
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, NoReturn

USAGE_ERROR = 2  # exit status for a user mistake (argparse's own)


class UsageError(Exception):
    """A mistake in how the tool was called; its message names the option."""


class Interrupted(BaseException):
    """SIGTERM, raised in the main thread like Ctrl-C's KeyboardInterrupt (so ``finally``
    blocks run and what is finished gets saved)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class ArgumentParser(argparse.ArgumentParser):
    """argparse with one-line errors (``error: …``, exit 2) and a ``--debug`` flag."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.add_argument("--debug", action="store_true",
                          help="show the traceback of an error instead of one line")

    def error(self, message: str) -> NoReturn:
        _print_error(f"{message} (see {self.prog} --help)")
        raise SystemExit(USAGE_ERROR)


def _print_error(message: str) -> None:
    print(f"error: {' '.join(str(message).split())}", file=sys.stderr, flush=True)


# --- argument types: each names what was wrong --------------------------------------------
def _number(text: str, kind: type) -> float:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    value = _number(text, float)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0 (got {text})")
    return value


def non_negative_float(text: str) -> float:
    value = _number(text, float)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0 (got {text})")
    return value


def finite_float(text: str) -> float:
    return _number(text, float)


def positive_int(text: str) -> int:
    value = int(_number(text, int))
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1 (got {text})")
    return value


def non_negative_int(text: str) -> int:
    value = int(_number(text, int))
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0 (got {text})")
    return value


def int_range(low: int, high: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        value = int(_number(text, int))
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in {low}..{high} (got {text})")
        return value
    parse.__name__ = f"integer {low}..{high}"
    return parse


def parsed(parser: argparse.ArgumentParser, option: str, text: object,
           parse: Callable[..., Any], *more: object) -> Any:
    """``parse(text, *more)``, a ValueError from it told as the option's mistake:
    ``error: OPTION TEXT: why``."""
    try:
        return parse(text, *more)
    except ValueError as error:
        parser.error(f"{option} {text}: {error}")


def robot_file(text: str) -> str:
    """A robot file (``robot.json``, as ``ubot-calibrate`` writes it) that reads as a
    robot: its path, checked now (every error names the file and what is wrong)."""
    from ubot_env.sysid.robot_file import RobotFileError, read_robot_file

    try:
        read_robot_file(text)
    except RobotFileError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


ROBOT_HELP = ("a robot file (robot.json from ubot_cli.calibrate): every robot is that robot, "
              "exactly as identified (default: the U-bot's design, each robot drawn within "
              "its manufacturing tolerances)")


# --- outputs, checked before the work -----------------------------------------------------
def _writable_dir(path: Path) -> str | None:
    """Why files cannot be created in ``path`` (made if missing), or None if they can."""
    existing = path
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        return f"{existing} is not a folder"
    from ubot_env.files import unwritable

    why = unwritable(existing)
    return f"{existing} is not writable ({why})" if why else None


def output_problem(path: Path, *, suffixes: Iterable[str] = (), folder: bool = False) -> \
        str | None:
    """Why ``path`` cannot be written as a file (or, ``folder``, made as a folder), or None.
    Nothing is created."""
    path = Path(path)
    suffixes = tuple(suffixes)
    if folder:
        if path.exists() and not path.is_dir():
            return f"{path} exists and is not a folder"
        return _writable_dir(path)
    if suffixes and path.suffix.lower() not in suffixes:
        return f"{path} must end in {' or '.join(suffixes)}"
    if path.is_dir():
        return f"{path} is a folder"
    if path.exists() and not os.access(path, os.W_OK):
        return f"{path} is not writable"
    return _writable_dir(path.parent)


def check_output_file(parser: argparse.ArgumentParser, option: str, path: Path, *,
                      suffixes: Iterable[str] = ()) -> None:
    problem = output_problem(path, suffixes=suffixes)
    if problem:
        parser.error(f"{option}: {problem}")


def check_output_folder(parser: argparse.ArgumentParser, option: str, path: Path) -> None:
    problem = output_problem(path, folder=True)
    if problem:
        parser.error(f"{option}: {problem}")


def write_atomically(path: Path, data: bytes | str) -> None:
    """``ubot_env.files.write_atomically``: a file whole or not at all. (Imported when used,
    so that a tool importing this module does not import the simulator: build_native.)"""
    from ubot_env.files import write_atomically as write

    write(path, data)


# --- the optional extras: a missing one is one line naming it, before any work -------------
DISTRIBUTION = "ubot-soccer"
EXTRAS: dict[str, dict[str, str]] = {
    # extra -> {module a tool imports: the distribution in pyproject.toml's extra that brings it}
    "train": {"stable_baselines3": "stable-baselines3", "torch": "torch",
              "tensorboard": "tensorboard", "scipy": "scipy"},
    "tune": {"optuna": "optuna", "cmaes": "cmaes", "control": "control", "scipy": "scipy",
             "pandas": "pandas"},
    "render": {"pygame": "pygame", "imageio_ffmpeg": "imageio-ffmpeg"},
    "field": {"serial": "pyserial", "google.protobuf": "protobuf"},
    "scale": {"ray": "ray"},
    "ecosystem": {"torchrl": "torchrl", "tensordict": "tensordict", "supersuit": "supersuit"},
    "peers": {"vmas": "vmas"},
    "native": {"mypy": "mypy"},
    "dev": {"pyinstrument": "pyinstrument"},
}


def _importable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a parent package missing (google for google.protobuf)
        return False


def install_hint(extras: Iterable[str]) -> str:
    extras = sorted(set(extras))
    named = " and ".join(f"'{e}'" for e in extras)
    return (f"the {named} extra{'s' if len(extras) > 1 else ''}: "
            f"pip install '{DISTRIBUTION}[{','.join(extras)}]'")


def require(needs: dict[str, str]) -> None:
    """``needs``: module -> what needs it (``--blue trained``). Raises one UsageError naming
    what cannot run and the extras that bring its missing modules, with the command that
    installs them; checked before any work."""
    missing = {module: what for module, what in needs.items() if not _importable(module)}
    if missing:
        whats = list(dict.fromkeys(missing.values()))
        extras = [extra_of(module) or module for module in missing]
        raise UsageError(f"{', '.join(whats)} need{'s' if len(whats) == 1 else ''} "
                         f"{install_hint(extras)}")


def require_extra(extra: str, what: str) -> None:
    """``what`` (training, the PID tuner) needs all of ``extra``: one line if any is missing."""
    require(dict.fromkeys(EXTRAS[extra], what))


def _of(module: str | None) -> tuple[str, str] | None:
    """(extra, distribution) that brings ``module`` (a module of it, or a package above it:
    ``google`` for ``google.protobuf``), or None."""
    for extra, modules in EXTRAS.items():
        for name, distribution in modules.items():
            if module and (module == name or module.startswith(name + ".")
                           or name.startswith(module + ".")):
                return extra, distribution
    return None


def extra_of(module: str | None) -> str | None:
    """The extra that brings ``module``, or None."""
    found = _of(module)
    return found[0] if found else None


def _not_installed(error: ModuleNotFoundError) -> str | None:
    """The one line for an import of one of our extras' modules that failed, or None."""
    found = _of(error.name)
    if found is None:
        return None
    return f"{found[1]} is not installed; it comes with {install_hint([found[0]])}"


# --- running a tool -----------------------------------------------------------------------
def _raise_interrupted(signum: int, _frame: object) -> None:
    raise Interrupted(signum)


def _is_parameter_error(error: Exception) -> bool:
    """A config value that failed its check (``controllers.param_checks.ParameterError``):
    the user's value was wrong. (Never imported here: if the module is not loaded, it is not
    one.)"""
    config = sys.modules.get("controllers.param_checks")
    return config is not None and isinstance(error, config.ParameterError)


def run(main: Callable[[list[str] | None], object], argv: list[str] | None = None) -> NoReturn:
    """Run a tool's ``main`` and exit: 0 when it returns, 2 with one line for a user mistake,
    130 on Ctrl-C, 143 on SIGTERM (each after ``main``'s own clean-up has run), 1 with one
    line (or, with ``--debug``, the traceback) for anything else."""
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    previous = signal.signal(signal.SIGTERM, _raise_interrupted)
    try:
        main(argv)
    except SystemExit:
        raise
    except KeyboardInterrupt:
        _print_error("interrupted (Ctrl-C)")
        raise SystemExit(130) from None
    except Interrupted as stop:
        _print_error(f"stopped ({stop})")
        raise SystemExit(128 + stop.signum) from None
    except ModuleNotFoundError as error:
        line = _not_installed(error)
        if line is None:  # not one of ours to install: a crash
            _crash(error, debug)
        if debug:
            traceback.print_exc()
        _print_error(line)
        raise SystemExit(USAGE_ERROR) from None
    except Exception as error:
        if isinstance(error, UsageError) or _is_parameter_error(error):
            if debug:
                traceback.print_exc()
            _print_error(str(error))
            raise SystemExit(USAGE_ERROR) from None
        _crash(error, debug)
    finally:
        signal.signal(signal.SIGTERM, previous)
    raise SystemExit(0)


def _crash(error: Exception, debug: bool) -> NoReturn:
    """A crash: one line unless asked for the traceback; exit 1."""
    if debug:
        traceback.print_exc()
    _print_error(f"{type(error).__name__}: {error}"
                 + ("" if debug else " (run again with --debug for the traceback)"))
    raise SystemExit(1) from None


def run_module(module: str, function: str = "main") -> NoReturn:
    """A console entry point: import the tool ``module`` and :func:`run` its ``function``. The
    import is inside the same guard, so a tool whose extra is missing says so in one line
    even when the module itself imports it."""
    import importlib

    argv = sys.argv[1:]
    try:
        tool = importlib.import_module(module)
    except ModuleNotFoundError as error:
        line = _not_installed(error)
        if line is None or "--debug" in argv:
            raise
        _print_error(line)
        raise SystemExit(USAGE_ERROR) from None
    run(getattr(tool, function), argv)
