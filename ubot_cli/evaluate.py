"""Evaluate a team policy against another over N seeded matches; JSON, a markdown table, a GIF.

    python -m ubot_cli.evaluate --policy baseline --opponent still --matches 20 --duration 60
    python -m ubot_cli.evaluate --policy agents/policies/ppo_mlp.zip      # vs baseline, 200 × 120 s
    python -m ubot_cli.evaluate --policy random --opponent still --no-gif --workers 1

A policy is anything ``agents.registry.make_team`` accepts (``baseline``, ``still``,
``random``, a trained policy's file). The matches come in pairs: matches
``2j`` and ``2j + 1`` use seed ``seed + j``, the policy (A) blue in the first
and yellow in the second, so start-position luck cancels (with N odd the last
match is unpaired); everything is counted from A's side. The matches run on
``--workers`` processes (``agents.evaluation_matches.evaluate``), each playing a
match from scratch, so the results do not depend on the number of workers.
Written to ``--out``: ``matches.jsonl`` (the config, then each match as it
ends, so an interrupted evaluation keeps what it played and ``--resume`` plays
only the rest), ``eval.json`` (the config, every match with its seed, the
summary; ``"complete": false`` when stopped early), ``eval.md`` (the table)
and ``first_match.gif``. A folder that holds another evaluation is refused
unless ``--resume`` (same settings) or ``--overwrite``; every option, and
whether the outputs can be written, is checked before the first match. The bar for a
trained policy: over at least 200 matches, the lower bound of the Wilson 95 %
interval of its score rate (a draw counts as half a win) is above 50 %.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from dataclasses import asdict
from pathlib import Path

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from agents.evaluation import MatchRecord, Tally, markdown_table, summarise
from agents.evaluation_matches import EvaluationConfig, GifRequest, evaluate, match_env_settings
from agents.registry import TEAM_NAMES, make_team, modules_needed
from ubot_cli import cli
from ubot_env.vision import VISION_PROFILES

GIF_NAME = "first_match.gif"
MATCHES_NAME = "matches.jsonl"  # the config, then one line per finished match
OUTPUTS = (MATCHES_NAME, "eval.json", "eval.md", GIF_NAME)
# What decides a match: a resumed evaluation must agree on all of them (not on the count).
SAME_MATCHES = ("policy", "opponent", "seed", "vision", "duration_s", "robot")


def describe_seeds(config: EvaluationConfig, label: str) -> str:
    """How the matches were seeded, in words: ``seeds 0–99, each played with both colours
    (baseline blue first)``, the unpaired last match named when N is odd."""
    pairs, first = config.matches // 2, config.seed
    parts = []
    if pairs == 1:
        parts.append(f"seed {first}, played with both colours")
    elif pairs > 1:
        parts.append(f"seeds {first}–{first + pairs - 1}, each played with both colours")
    if pairs:
        parts[-1] += f" ({label} blue first)"
    if not config.paired:
        parts.append(f"seed {first + pairs} once, unpaired ({label} blue)")
    return "; ".join(parts)


def _fraction(text: str) -> float:
    value = cli.finite_float(text)
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"must lie strictly between 0 and 1 (got {text})")
    return value


def build_parser() -> cli.ArgumentParser:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", required=True,
                        help=f"A, the policy evaluated: {', '.join(TEAM_NAMES)} or a policy file")
    parser.add_argument("--opponent", default="baseline", help="B, the opponent")
    parser.add_argument("--matches", type=cli.positive_int, default=200)
    parser.add_argument("--seed", type=cli.non_negative_int, default=0,
                        help="matches 2j and 2j+1 both use seed + j, A's colour swapped")
    parser.add_argument("--robot", type=cli.robot_file, help=cli.ROBOT_HELP)
    parser.add_argument("--vision", default="ssl", choices=sorted(VISION_PROFILES),
                        help="ssl: 35-45 ms; lab: the paper's 0.5-1 s late frames")
    parser.add_argument("--duration", type=cli.positive_float, default=120.0,
                        help="match time, s")
    parser.add_argument("--workers", type=cli.positive_int, default=2, help="worker processes")
    parser.add_argument("--out", type=Path, default=Path("out/eval"),
                        help=f"folder for {MATCHES_NAME}, eval.json, eval.md and the GIF")
    parser.add_argument("--resume", action="store_true",
                        help=f"go on with the evaluation in --out (its {MATCHES_NAME}): play "
                             "only the matches not yet there")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an evaluation already in --out")
    parser.add_argument("--gif", action=argparse.BooleanOptionalAction, default=True,
                        help=f"write the first match as {GIF_NAME}")
    parser.add_argument("--gif-fps", type=cli.positive_float, default=5.0,
                        help="GIF frames per second of match time")
    parser.add_argument("--gif-speed", type=cli.positive_float, default=2.0,
                        help="GIF playback speed (2: twice real time)")
    parser.add_argument("--ppm", type=cli.positive_float, default=40.0,
                        help="GIF pixels per metre")
    parser.add_argument("--confidence", type=_fraction, default=0.95,
                        help="level of the reported intervals (the bar is always at 0.95)")
    parser.add_argument("--bootstrap", type=cli.positive_int, default=10_000,
                        help="bootstrap resamples for the mean goal difference (seeded by --seed)")
    return parser


def _check_teams(parser: cli.ArgumentParser, args: argparse.Namespace) -> None:
    """Both teams made once here, so a bad one fails before any worker starts."""
    teams = []
    for option, spec in (("--policy", args.policy), ("--opponent", args.opponent)):
        try:
            teams.append(make_team(spec))
        except Exception as error:  # a team that cannot be made is the user's to fix
            parser.error(f"{option}: {error}")
    try:
        match_env_settings(*teams)
    except ValueError as error:
        parser.error(f"--policy and --opponent cannot share a match: {error}")


def read_matches(path: Path) -> tuple[dict, list[MatchRecord]]:
    """The header (the config) and the records in ``matches.jsonl``; a last line cut short
    (the run was killed while writing it) is dropped. ValueError if it is not such a file."""
    lines = path.read_text(encoding="utf-8").splitlines()
    try:
        header = json.loads(lines[0])["config"]
    except (IndexError, ValueError, KeyError, TypeError):
        raise ValueError(f"{path} is not an evaluation's {MATCHES_NAME}") from None
    records = []
    for number, line in enumerate(lines[1:], start=2):
        try:
            records.append(MatchRecord.from_dict(json.loads(line)))
        except (ValueError, KeyError, TypeError):
            if number < len(lines):
                raise ValueError(f"{path}: line {number} is no match record") from None
    return header, records


def _previous_matches(parser: cli.ArgumentParser, args: argparse.Namespace,
                      config: EvaluationConfig) -> list[MatchRecord]:
    """The matches ``--resume`` keeps; refuses an --out that holds another evaluation."""
    path = args.out / MATCHES_NAME
    held = [name for name in OUTPUTS if (args.out / name).exists()]
    if args.resume and args.overwrite:
        parser.error("--resume and --overwrite: choose one")
    if not held or args.overwrite:
        return []
    if not args.resume:
        parser.error(f"--out: {args.out} holds an evaluation already ({', '.join(held)}): "
                     f"go on with it (--resume) or replace it (--overwrite)")
    if not path.is_file():
        parser.error(f"--resume: {args.out} holds no {MATCHES_NAME} to go on from")
    try:
        header, records = read_matches(path)
    except (ValueError, OSError) as error:
        parser.error(f"--resume: {error}")
    wanted = asdict(config)
    different = [f"{key} {header.get(key)!r} (now {wanted[key]!r})" for key in SAME_MATCHES
                 if header.get(key) != wanted[key]]
    if different:
        parser.error(f"--resume: {path} was played with other settings: "
                     f"{', '.join(different)}")
    return [r for r in records if r.index < config.matches]


def _resume_command(argv: list[str]) -> str:
    kept = [a for a in argv if a not in ("--resume", "--overwrite")]
    return shlex.join(["python", "-m", "ubot_cli.evaluate", *kept, "--resume"])


def main(argv: list[str] | None = None) -> dict:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = EvaluationConfig(args.policy, args.opponent, args.matches, args.seed,
                                  args.vision, args.duration, args.robot)
        gif = (GifRequest(args.out / GIF_NAME, args.gif_fps, args.gif_speed, args.ppm)
               if args.gif else None)
    except ValueError as error:
        parser.error(str(error))
    # the outputs, then the teams: all before the first match
    cli.check_output_folder(parser, "--out", args.out)
    for name in OUTPUTS:
        problem = cli.output_problem(args.out / name)
        if problem:
            parser.error(f"--out: {problem}")
    cli.require({**{module: f"{option} {name}" for option, name in (("--policy", args.policy),
                 ("--opponent", args.opponent)) for module in modules_needed(name)},
                 "scipy": "the intervals"})
    _check_teams(parser, args)
    done = _previous_matches(parser, args, config)
    if any(r.index == 0 for r in done):
        gif = None  # match 0 is not played again

    args.out.mkdir(parents=True, exist_ok=True)
    if args.overwrite:
        for name in OUTPUTS:
            (args.out / name).unlink(missing_ok=True)
    matches_path = args.out / MATCHES_NAME
    header = {"config": {**asdict(config), "workers": args.workers}}
    # Whole lines only: what a resume keeps is written again before anything is appended.
    cli.write_atomically(matches_path, "".join(
        json.dumps(line) + "\n" for line in [header, *(r.to_dict() for r in done)]))

    console = Console()
    progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TimeElapsedColumn(), TimeRemainingColumn(), console=console)
    task = progress.add_task(f"{args.policy} vs {args.opponent}", total=config.matches,
                             completed=len(done))
    finished: list[MatchRecord] = list(done)

    with open(matches_path, "a", encoding="utf-8") as log:
        def on_record(record: MatchRecord) -> None:
            log.write(json.dumps(record.to_dict()) + "\n")  # each match as it ends
            log.flush()
            os.fsync(log.fileno())
            finished.append(record)
            tally = Tally.of(finished)
            progress.update(task, advance=1, description=f"{args.policy} vs {args.opponent}: "
                            f"W {tally.wins} D {tally.draws} L {tally.losses}")

        try:
            with progress:
                run = evaluate(config, args.workers, gif=gif, on_record=on_record,
                               confidence=args.confidence, bootstrap_resamples=args.bootstrap,
                               done=done)
        except (KeyboardInterrupt, cli.Interrupted):
            # The reports tell what the log keeps, read back from it: a stop can land in
            # on_record between the log's line and the list (a SIGTERM did, once: the log
            # kept 4 matches and the report counted 3).
            log.flush()
            finished = read_matches(matches_path)[1]
            if finished:
                _write_reports(args, config, sorted(finished, key=lambda r: r.index), None,
                               None, complete=False)
            print(f"stopped after {len(finished)} of {config.matches} matches (kept in "
                  f"{matches_path}); go on with: {_resume_command(argv)}", file=sys.stderr,
                  flush=True)
            raise
    report, json_path, md_path, setting, table = _write_reports(
        args, config, run.records, run, gif if run.gif_frames else None, complete=True)
    console.print(f"\n{setting}\n\n{table}", markup=False, highlight=False, soft_wrap=True)
    console.print(f"{config.matches} matches in {run.wall_s:.1f} s wall on {args.workers} "
                  f"workers" + (f" ({len(done)} of them before, resumed)" if done else ""))
    for path in (matches_path, json_path, md_path, *([gif.path] if run.gif_frames else [])):
        console.print(f"wrote {path}", markup=False, highlight=False)
    if run.gif_error:  # the results are written: only the picture is missing
        raise RuntimeError(f"the GIF could not be written ({run.gif_error}); the results "
                           f"are in {json_path}")
    return {**report, "json": str(json_path), "markdown": str(md_path)}


def _write_reports(args: argparse.Namespace, config: EvaluationConfig,
                   records: list[MatchRecord], run, gif: GifRequest | None, *,
                   complete: bool) -> tuple[dict, Path, Path, str, str]:
    """eval.json and eval.md for ``records`` (all of them, or, not ``complete``, the matches
    finished before a stop), each written whole."""
    summary = run.summary if run is not None else summarise(
        records, args.confidence, args.bootstrap, config.seed)
    table = markdown_table(summary, args.policy, args.opponent)
    setting = (f"{config.matches} matches of {config.duration_s:g} s, "
               f"{describe_seeds(config, args.policy)}, vision {config.vision}.")
    if not complete:
        setting += f" Stopped early: {len(records)} of them played."
    json_path, md_path = args.out / "eval.json", args.out / "eval.md"
    report = {"config": {**asdict(config),
                         "env_settings": run.env_settings if run is not None else None,
                         "workers": args.workers,
                         "confidence": args.confidence, "bootstrap_resamples": args.bootstrap},
              "matches": [r.to_dict() for r in records],
              "summary": summary.to_dict(),
              "gif": ({"path": str(gif.path), "frames": run.gif_frames} if gif else None),
              "wall_s": run.wall_s if run is not None else None}
    if not complete:
        report["complete"] = False
    cli.write_atomically(json_path, json.dumps(report, indent=2) + "\n")
    cli.write_atomically(md_path, f"# Evaluation: {args.policy} vs {args.opponent}\n\n"
                                  f"{setting}\n\n{table}")
    return report, json_path, md_path, setting, table


if __name__ == "__main__":
    cli.run(main)
