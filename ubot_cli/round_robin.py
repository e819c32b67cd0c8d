"""A round robin: every pairing of some teams, N paired matches each; a cross table.

    python -m ubot_cli.round_robin --teams baseline trained agents/policies/pure_ppo.zip
    python -m ubot_cli.round_robin --teams baseline trained random --matches 20 --duration 60
    python -m ubot_cli.round_robin ... --resume     # after Ctrl-C: play only what is missing

Each pairing A vs B (A listed first) is one evaluation by ``ubot_cli.evaluate``, in
``--out/<A>_vs_<B>/`` with its own ``matches.jsonl``, ``eval.json`` and ``eval.md``: the same
seeds (matches ``2j`` and ``2j + 1`` use seed ``seed + j``, colours swapped), the same
intervals, the same resume. ``round_robin.json`` has every pairing's summary and
``round_robin.md`` the cross table: the row team's score rate (a draw counts half) against
the column team, with its Wilson interval, and each team's mean score rate over its
pairings. A stopped round robin keeps every match it finished; ``--resume`` goes on with
the pairing it was in and plays the rest.
"""

from __future__ import annotations

import json
import shlex
import sys
from itertools import combinations
from pathlib import Path

from agents.registry import TEAM_NAMES
from ubot_cli import cli, evaluate
from ubot_env.vision import VISION_PROFILES

TABLE_NAME = "round_robin.md"
REPORT_NAME = "round_robin.json"


def team_label(spec: str) -> str:
    """A short name for a team: its specifier, or a policy file's or folder's stem."""
    path = Path(spec)
    if spec.endswith(".zip"):
        return path.stem
    if "/" in spec or "\\" in spec:
        return path.name
    return spec


def build_parser() -> cli.ArgumentParser:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--teams", nargs="+", required=True,
                        help=f"two or more teams: {', '.join(TEAM_NAMES)} or policy "
                             "files, each named once")
    parser.add_argument("--matches", type=cli.positive_int, default=200,
                        help="matches per pairing")
    parser.add_argument("--seed", type=cli.non_negative_int, default=0)
    parser.add_argument("--vision", default="ssl", choices=sorted(VISION_PROFILES))
    parser.add_argument("--duration", type=cli.positive_float, default=120.0,
                        help="match time, s")
    parser.add_argument("--workers", type=cli.positive_int, default=2)
    parser.add_argument("--out", type=Path, default=Path("out/round_robin"))
    parser.add_argument("--resume", action="store_true",
                        help="go on with the round robin in --out: play only what is missing")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace a round robin already in --out")
    return parser


def pairing_folder(out: Path, a: str, b: str) -> Path:
    return out / f"{team_label(a)}_vs_{team_label(b)}"


def cross_table(teams: list[str], pairings: list[dict]) -> str:
    """The row team's score rate against the column team (Wilson 95 % interval below it),
    and its mean over its pairings."""
    labels = [team_label(t) for t in teams]
    rate: dict[tuple[str, str], tuple[float, float, float]] = {}
    for p in pairings:
        s = p["summary"]
        low, high = s["score_interval"]
        rate[p["a"], p["b"]] = (s["score_rate"], low, high)
        rate[p["b"], p["a"]] = (1.0 - s["score_rate"], 1.0 - high, 1.0 - low)
    lines = ["| row vs column | " + " | ".join(labels) + " | mean |",
             "| --- |" + " ---: |" * (len(labels) + 1)]
    for row, label in zip(teams, labels, strict=True):
        cells, rates = [], []
        for column in teams:
            if column == row:
                cells.append("—")
            elif (row, column) in rate:
                r, low, high = rate[row, column]
                rates.append(r)
                cells.append(f"{100 * r:.1f} % ({100 * low:.0f}–{100 * high:.0f})")
            else:
                cells.append("not played")
        mean = f"{100 * sum(rates) / len(rates):.1f} %" if rates else "—"
        lines.append(f"| **{label}** | " + " | ".join(cells) + f" | {mean} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> dict:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    teams = list(args.teams)
    if len(teams) < 2:
        parser.error(f"--teams: a round robin needs two teams or more (got {len(teams)})")
    labels = [team_label(t) for t in teams]
    twice = sorted({label for label in labels if labels.count(label) > 1})
    if twice:
        parser.error(f"--teams: each team once, with a name of its own (twice: "
                     f"{', '.join(twice)})")
    if args.resume and args.overwrite:
        parser.error("--resume and --overwrite: choose one")
    cli.check_output_folder(parser, "--out", args.out)
    held = [name for name in (REPORT_NAME, TABLE_NAME) if (args.out / name).exists()]
    if held and not (args.resume or args.overwrite):
        parser.error(f"--out: {args.out} holds a round robin already ({', '.join(held)}): "
                     f"go on with it (--resume) or replace it (--overwrite)")

    common = ["--matches", str(args.matches), "--seed", str(args.seed), "--vision", args.vision,
              "--duration", repr(args.duration), "--workers", str(args.workers), "--no-gif"]
    pairings: list[dict] = []
    for a, b in combinations(teams, 2):
        folder = pairing_folder(args.out, a, b)
        mode = []
        if args.overwrite:
            mode = ["--overwrite"]
        elif args.resume and (folder / evaluate.MATCHES_NAME).exists():
            mode = ["--resume"]
        print(f"\n{team_label(a)} vs {team_label(b)} → {folder}", flush=True)
        try:
            report = evaluate.main(["--policy", a, "--opponent", b, *common, "--out",
                                    str(folder), *mode])
        except (KeyboardInterrupt, cli.Interrupted):
            kept = [x for x in argv if x not in ("--resume", "--overwrite")]
            print("round robin stopped; go on with: " + shlex.join(
                ["python", "-m", "ubot_cli.round_robin", *kept, "--resume"]),
                file=sys.stderr, flush=True)
            raise
        pairings.append({"a": a, "b": b, "folder": str(folder), "summary": report["summary"],
                         "wall_s": report["wall_s"]})

    table = cross_table(teams, pairings)
    setting = (f"{args.matches} matches of {args.duration:g} s per pairing (seeds "
               f"{args.seed}–{args.seed + max(0, args.matches // 2 - 1)}, each with both "
               f"colours), vision {args.vision}. Each cell: the row team's score rate (W + D/2)"
               f"/N against the column team, Wilson 95 % interval in brackets.")
    result = {"teams": teams, "matches": args.matches, "seed": args.seed,
              "vision": args.vision, "duration_s": args.duration, "pairings": pairings}
    cli.write_atomically(args.out / REPORT_NAME, json.dumps(result, indent=2) + "\n")
    cli.write_atomically(args.out / TABLE_NAME, f"# Round robin\n\n{setting}\n\n{table}")
    print(f"\n{setting}\n\n{table}\nwrote {args.out / REPORT_NAME} and {args.out / TABLE_NAME}")
    return {**result, "table": table}


if __name__ == "__main__":
    cli.run(main)
