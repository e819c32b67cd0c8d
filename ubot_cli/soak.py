"""Soak the 2v2 env: many ticks of back-to-back matches, every tick and step checked.

    python -m ubot_cli.soak --blue random --yellow random --ticks 1000000 --json out/soak.json

What is checked, and how: :mod:`agents.soak`.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from agents.registry import TEAM_NAMES
from agents.soak import SoakReport, soak
from controllers.param_checks import ParameterError
from ubot_cli import cli
from ubot_env.params import WorldParams
from ubot_env.referee import MatchRules
from ubot_env.vision import VISION_PROFILES


def _table(reports: list[SoakReport]):
    from rich.table import Table

    table = Table(title="soak")
    table.add_column("figure")
    for r in reports:
        table.add_column(f"{r.blue} v {r.yellow}", justify="right")
    rows = [
        ("ticks (20 ms)", "{:,}", "ticks"), ("match time, s", "{:,.0f}", "match_s"),
        ("episodes", "{}", "episodes"), ("wall time, s", "{:.0f}", "wall_s"),
        ("goals", "{}", "goals"),
        ("max ball into a body, mm", "{:.2f}", "max_ball_penetration_mm"),
        ("ticks ball > tolerance in a body", "{}", "ball_squeezes"),
        ("max robot circle overlap, mm", "{:.1f}", "max_robot_overlap_mm"),
        ("min wall clearance, mm", "{:.1f}", "min_wall_clearance_mm"),
        ("commands/s per robot", "{:.2f}", "commands_per_s"),
        ("statuses/s per robot", "{:.2f}", "statuses_per_s"),
        ("traced memory start, KiB", "{:.0f}", "memory_start_kib"),
        ("traced memory end, KiB", "{:.0f}", "memory_end_kib"),
        ("growth per episode, KiB", "{:.2f}", "memory_growth_per_episode_kib"),
        ("resident memory start, MiB", "{:.1f}", "rss_start_mib"),
        ("resident memory end, MiB", "{:.1f}", "rss_end_mib"),
        ("resident growth per episode, KiB", "{:.1f}", "rss_growth_per_episode_kib"),
    ]
    for name, fmt, attr in rows:
        table.add_row(name, *(fmt.format(getattr(r, attr)) for r in reports))
    table.add_row("events", *(", ".join(f"{k} {v}" for k, v in sorted(r.events.items()))
                              for r in reports))
    table.add_row("violations", *(", ".join(f"{k} {v}" for k, v in r.violations.items())
                                  or "none" for r in reports))
    return table


def main(argv: list[str] | None = None) -> int:
    parser = cli.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--blue", choices=TEAM_NAMES, default=None)
    parser.add_argument("--yellow", choices=TEAM_NAMES, default=None)
    parser.add_argument("--ticks", type=cli.positive_int, default=1_000_000,
                        help="20 ms match ticks")
    parser.add_argument("--duration", type=cli.positive_float, default=120.0,
                        help="s per match")
    parser.add_argument("--seed", type=cli.non_negative_int, default=0)
    parser.add_argument("--vision", default="ssl", choices=sorted(VISION_PROFILES))
    parser.add_argument("--tolerance-mm", type=cli.non_negative_float, default=5.0)
    parser.add_argument("--no-tracemalloc", action="store_true")
    parser.add_argument("--json", type=Path, default=None, help="write the reports here")
    args = parser.parse_args(argv)
    if args.json is not None:
        cli.check_output_file(parser, "--json", args.json, suffixes=(".json",))
    try:
        rules = MatchRules(duration_s=args.duration)
        rules.ticks(rules.duration_s, WorldParams().timing.tick_ms, "duration_s")
    except ParameterError as error:
        parser.error(f"--duration: {error}")
    if args.blue is None and args.yellow is None:
        pairings = [("random", "random"), ("baseline", "baseline")]
    else:
        pairings = [(args.blue or "random", args.yellow or args.blue or "random")]
    from rich.console import Console
    from rich.progress import Progress

    reports: list[SoakReport] = []

    def save(current: SoakReport | None = None) -> None:  # after every episode: partial runs
        if args.json is not None:
            done = reports + ([current] if current is not None else [])
            args.json.parent.mkdir(parents=True, exist_ok=True)
            cli.write_atomically(args.json, json.dumps(
                [{**asdict(r), "ok": r.ok} for r in done], indent=2))

    with Progress() as bar:
        for blue, yellow in pairings:
            task = bar.add_task(f"{blue} v {yellow}", total=args.ticks)
            reports.append(soak(blue, yellow, args.ticks, args.duration, args.seed, args.vision,
                                args.tolerance_mm, trace_memory=not args.no_tracemalloc,
                                progress=lambda n, t=task: bar.update(t, completed=n),
                                on_episode=save))
    save()
    Console().print(_table(reports))
    for r in reports:
        for line in r.first_violations:
            print(f"{r.blue} v {r.yellow}: {line}")
    return 0 if all(r.ok for r in reports) else 1


def exit_with_status(argv: list[str] | None) -> None:
    status = main(argv)
    if status:
        raise SystemExit(status)  # a check failed: a finding, not a crash


if __name__ == "__main__":
    cli.run(exit_with_status)
