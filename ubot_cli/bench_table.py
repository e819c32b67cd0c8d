"""What the benchmark tools share: the printed table, the goal line, JSON (the timing and
the ratios are :mod:`ubot_env.benchmark`'s)."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

from ubot_cli import cli
from ubot_env.peer_benchmark import default_core


def print_table(rows: dict[str, dict], columns: Sequence[tuple[str, str, str]],
                name_width: int = 12) -> None:
    """Rows as a table; ``columns`` are (heading, row key, format) and a missing key prints
    blank."""
    print(f"{'':<{name_width}}" + "".join(f" {h:>{max(8, len(h))}}" for h, _, _ in columns))
    for name, row in rows.items():
        cells = []
        for heading, key, fmt in columns:
            width = max(8, len(heading))
            cells.append(f" {format(row[key], fmt):>{width}}" if key in row else
                         f" {'':>{width}}")
        print(f"{name:<{name_width}}" + "".join(cells))


def report_goal(what: str, factor: float, goal: float) -> bool:
    met = factor >= goal
    print(f"goal: {what} ≥ {goal:.0f}× real time — {'met' if met else 'NOT met'} ({factor:.0f}×)")
    return met


def check_json_output(parser: cli.ArgumentParser, path: Path | None) -> None:
    """``--json``, if given, must be a .json file that can be written: checked before the
    benchmark runs."""
    if path is not None:
        cli.check_output_file(parser, "--json", path, suffixes=(".json",))


def chosen_core(parser: cli.ArgumentParser, core: int | None) -> int | None:
    """The core a one-core benchmark pins to: ``--core``, checked against the cores this
    process may use (a usage error otherwise), or by default the last of them."""
    if core is None:
        return default_core()
    if hasattr(os, "sched_getaffinity") and core not in os.sched_getaffinity(0):
        parser.error(f"--core: {core} is not one this process may run on "
                     f"({sorted(os.sched_getaffinity(0))})")
    return core


def write_json(path: Path | None, rows: dict) -> None:
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        cli.write_atomically(path, json.dumps(rows, indent=2))


TIMING_COLUMNS = (("µs/tick", "us_per_tick", ".1f"), ("× real time", "real_time_factor", ".0f"),
                  ("× bare", "ratio_to_bare", ".2f"))
