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
a :class:`ubot_env.config.ParameterError` (a config value that failed its check) is a user
mistake too when it escapes ``main``.
"""

from __future__ import annotations

import argparse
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
    """A robot file (``robot.json``, as ``ubot_cli.calibrate`` writes it) that reads as a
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


# --- running a tool -----------------------------------------------------------------------
def _raise_interrupted(signum: int, _frame: object) -> None:
    raise Interrupted(signum)


def _is_parameter_error(error: Exception) -> bool:
    """A config value that failed its check (``ubot_env.config.ParameterError``): the user's
    value was wrong. (Never imported here: if the module is not loaded, it is not one.)"""
    config = sys.modules.get("ubot_env.config")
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
    except Exception as error:
        if isinstance(error, UsageError) or _is_parameter_error(error):
            if debug:
                traceback.print_exc()
            _print_error(str(error))
            raise SystemExit(USAGE_ERROR) from None
        # a crash: one line unless asked for the traceback
        if debug:
            traceback.print_exc()
        _print_error(f"{type(error).__name__}: {error}"
                     + ("" if debug else " (run again with --debug for the traceback)"))
        raise SystemExit(1) from None
    finally:
        signal.signal(signal.SIGTERM, previous)
    raise SystemExit(0)
