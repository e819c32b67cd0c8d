"""Compile the hot modules with mypyc into build/native (ubot_compiled.build does the work).

    python -m ubot_cli.build_native             # compile (about 50 s on one core)
    python -m ubot_cli.build_native --if-stale  # only if missing or out of date: `make native`
    python -m ubot_cli.build_native --status    # whether a run here would use it, and why

The build runs in a scratch folder and replaces build/native only when it is whole. If it
fails (no C compiler, a mypyc error), build/native holds a manifest saying why, the
packages run as plain Python, and the exit status is 1; `make` carries on.
"""

from __future__ import annotations

import sys

import ubot_compiled
from ubot_cli import cli
from ubot_compiled import build


def main(argv: list[str] | None = None) -> int:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    when = parser.add_mutually_exclusive_group()
    when.add_argument("--status", action="store_true", help="report, build nothing")
    when.add_argument("--if-stale", action="store_true",
                      help="build only when the build is missing or out of date")
    parser.add_argument("--verbose", action="store_true", help="show the compiler's output")
    args = parser.parse_args(argv)
    state = ubot_compiled._check()  # not state(): no warning about the build being replaced
    if args.status:
        print(state)
        return 0 if state.active else 1
    if not ubot_compiled.SOURCE_CHECKOUT:
        parser.error(f"the compiled build is made only in a source checkout (this is an "
                     f"installed package, in {ubot_compiled.ROOT}): it runs as plain Python")
    if args.if_stale and (state.active or build.is_failed_build_current()):
        print(f"build/native: {state}")
        return 0
    try:
        seconds = build.build(verbose=args.verbose)
    except (RuntimeError, OSError, ImportError) as error:
        build.record_failure(str(error).splitlines()[0])
        print(f"{error}\nThe packages will run as plain Python (same results, slower).",
              file=sys.stderr)
        return 1
    print(f"compiled {len(build.COMPILED_MODULES)} modules with mypyc in {seconds:.0f} s "
          f"into {ubot_compiled.NATIVE_DIR} (the manifest covers "
          f"{len(build.source_digests())} source files)")
    return 0


def exit_with_status(argv: list[str] | None) -> None:
    status = main(argv)
    if status:
        raise SystemExit(status)  # no build (or none active): said on stderr, not a crash


if __name__ == "__main__":
    cli.run(exit_with_status)
