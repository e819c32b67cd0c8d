"""What N matches in one process give: arenas one after another, in lockstep, without the plant.

Steps N arenas (``ubot_cli.bench_arena``'s busy 4-robot arena, each with its own noise) in
one process on one core, three ways (``ubot_env.benchmark.bench_arenas``):

* one after another: each arena's ``Arena.step`` in turn, as N envs in a ``DummyVecEnv``;
* in lockstep: every arena's work around its plant, then all N plants in one compiled call
  per substep (``ubot_env.lockstep``), bit for bit the same matches;
* no plant: each world only counts its substeps, so the physics costs nothing: no batching
  of the physics can do better than this.

Rounds are interleaved (every N and way once per round, the order rotating), and the table
gives the median aggregate real-time factor (simulated seconds of all N matches per wall
second) and each way's median per-round ratio to "one after another" at the same N.

    python -m ubot_cli.bench_lockstep [--sizes 1 4 16] [--ticks 500] [--rounds 5]
"""

from __future__ import annotations

import statistics
from pathlib import Path

from ubot_cli import cli
from ubot_cli.bench_table import check_json_output, chosen_core, print_table, write_json
from ubot_env.benchmark import ARENA_MODES, bench_arenas, fresh_arenas, target_table
from ubot_env.peer_benchmark import cpu_model, pinned, rotation

WARM_UP_TICKS = 25
COLUMNS = (("aggregate ×RT", "rtf_median", ".1f"),
           ("per match ×RT", "rtf_per_match", ".1f"), ("÷ one after another", "ratio", ".3f"))


def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=cli.positive_int, nargs="+", default=[1, 4, 16],
                        help="numbers of arenas in one process")
    parser.add_argument("--ticks", type=cli.positive_int, default=500,
                        help="20 ms ticks of every arena per round")
    parser.add_argument("--rounds", type=cli.positive_int, default=5, help="interleaved rounds")
    parser.add_argument("--core", type=cli.non_negative_int,
                        help="the core to run on (default: the last this process may use)")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    check_json_output(parser, args.json)
    core = chosen_core(parser, args.core)

    targets = target_table(max(args.ticks, WARM_UP_TICKS))
    runs = {(n, mode): fresh_arenas(n) for n in args.sizes for mode in ARENA_MODES}
    names = list(runs)
    tick_s = 0.02
    walls: dict[tuple[int, str], list[float]] = {key: [] for key in names}
    with pinned(core):
        for key in names:  # compile and warm up
            bench_arenas(runs[key], WARM_UP_TICKS, targets, key[1])
        for k in range(args.rounds):
            for key in rotation(names, k):
                walls[key].append(bench_arenas(runs[key], args.ticks, targets, key[1]))
    rows = {}
    for (n, mode), wall in walls.items():
        factors = [n * args.ticks * tick_s / w for w in wall]
        base = walls[(n, ARENA_MODES[0])]
        rows[f"N={n} {mode}"] = {
            "n": n, "mode": mode, "rtf_median": statistics.median(factors),
            "rtf_per_match": statistics.median(factors) / n,
            "ratio": statistics.median(b / w for b, w in zip(base, wall, strict=True))}
    where = f"core {core}" if core is not None else "not pinned"
    print(f"{cpu_model()}; one core ({where}); N busy 4-robot arenas (lab vision) in one "
          f"process, {args.ticks} ticks each per round, {args.rounds} interleaved rounds")
    print_table(rows, COLUMNS, name_width=22)
    write_json(args.json, {"cpu": cpu_model(), "core": core, "ticks": args.ticks,
                           "rounds": args.rounds, "rows": rows})
    return rows


if __name__ == "__main__":
    cli.run(main)
