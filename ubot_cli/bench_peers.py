"""The 2v2 env beside its peers, VMAS and rSoccer, in one run on one core; table and JSON.

    python -m ubot_cli.bench_peers --rsoccer-python /work/anchors/rsoccer-venv/bin/python
    python -m ubot_cli.bench_peers --rounds 3 --round-seconds 0.5 --json out/bench_peers.json

Real-time factors (simulated seconds per wall second), random actions, each system alone
on one core (one torch thread): ``UbotSoccer2v2.step`` (0.1 s a step), bare pymunk over
the same bodies (``ubot_cli.bench``'s first row, 20 ms a step), VMAS football 2v2 with one
env (0.1 s) and rSoccer's VSS-v0 (25 ms). Each system is made once and warmed up; then in
each round every system runs once for about ``--round-seconds``, in an order that rotates
from round to round (:mod:`ubot_env.peer_benchmark`). The table gives min, median and max
over the rounds, and "ubot ÷ it", the median over the rounds of that round's ratio of the
2v2 env's factor to the system's: ubot/VMAS and ubot/rSoccer.

VMAS runs in this process where it is installed (the ``peers`` extra), or under
``--vmas-python``; rSoccer needs gym 0.26 and protobuf 3.20, so it runs under the python of
its own venv, ``--rsoccer-python`` (docs/performance.md says how to build both). A peer
that is not there is a line saying so and how to get it; the others are measured anyway.
"""

from __future__ import annotations

import contextlib
import importlib.util
import sys
from pathlib import Path

import ubot_compiled as compiled
from ubot_cli import cli
from ubot_cli.bench_table import check_json_output, chosen_core, print_table, write_json
from ubot_env.peer_benchmark import (
    REFERENCE,
    PeerUnavailable,
    cpu_model,
    open_system,
    pinned,
    rounds_of,
    steps_for,
    summary,
)

LABELS = {"ubot": "ubot 2v2 (env.step)", "pymunk": "bare pymunk (4 robots + ball)",
          "vmas": "VMAS football 2v2", "rsoccer": "rSoccer VSS-v0"}
RATIOS = {"vmas": "ubot/VMAS", "rsoccer": "ubot/rSoccer"}
HOW_TO_GET = {
    "vmas": ("install torch==2.13.0 first, then " + cli.install_hint(["peers"])
             + "; or give --vmas-python, the python of a venv that has vmas"),
    "rsoccer": ("build it in a venv of its own (docs/performance.md, 'Building the peers'), "
                "then give --rsoccer-python <that venv>/bin/python"),
}
COLUMNS = (("step s", "step_s", ".3f"), ("steps/round", "steps_per_round", "d"),
           ("min ×RT", "rtf_min", ".1f"), ("median ×RT", "rtf_median", ".1f"),
           ("max ×RT", "rtf_max", ".1f"), ("ubot ÷ it", "ratio_of_reference", ".2f"),
           ("version", "version", ""))


def where_to_run(args) -> tuple[dict[str, str | None], dict[str, str]]:
    """Each system to measure -> the python to run it under (None: this process), and each
    peer left out -> why."""
    where: dict[str, str | None] = {"ubot": None}
    if not args.no_pymunk:
        where["pymunk"] = None
    skipped = {}
    if args.vmas_python is not None:
        where["vmas"] = args.vmas_python
    elif importlib.util.find_spec("vmas") is not None:
        where["vmas"] = None
    else:
        skipped["vmas"] = "vmas is not installed here"
    if args.rsoccer_python is not None:
        where["rsoccer"] = args.rsoccer_python
    else:
        skipped["rsoccer"] = "no --rsoccer-python given"
    return where, skipped


def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=cli.positive_int, default=5,
                        help="rounds; each runs every system once")
    parser.add_argument("--round-seconds", type=cli.positive_float, default=2.0,
                        help="wall seconds of each system in each round (about)")
    parser.add_argument("--seed", type=cli.non_negative_int, default=0)
    parser.add_argument("--core", type=cli.non_negative_int,
                        help="the core to run on (default: the last this process may use)")
    parser.add_argument("--rsoccer-python", help="the python of rSoccer's venv")
    parser.add_argument("--vmas-python",
                        help="the python of a venv with vmas (default: this one, if it has it)")
    parser.add_argument("--no-pymunk", action="store_true", help="leave out bare pymunk")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    check_json_output(parser, args.json)
    core = chosen_core(parser, args.core)

    where, skipped = where_to_run(args)
    steps: dict[str, int] = {}
    with pinned(core), contextlib.ExitStack() as stack:
        systems = {}
        for name, python in where.items():
            try:
                system = open_system(name, args.seed, core, python)
                stack.callback(system.close)
                steps[name] = steps_for(system, args.round_seconds)
            except PeerUnavailable as error:
                skipped[name] = str(error)
                continue
            systems[name] = system
        factors, failed = rounds_of(systems, steps, args.rounds)
    skipped.update(failed)
    rows = summary(factors, REFERENCE)
    for name, row in rows.items():
        row.update(label=LABELS[name], step_s=systems[name].step_s,
                   steps_per_round=steps[name], version=systems[name].version)
    ratios = {RATIOS[name]: rows[name]["ratio_of_reference"]
              for name in RATIOS if "ratio_of_reference" in rows.get(name, {})}
    missing = {name: f"{reason}; {HOW_TO_GET[name]}" if name in HOW_TO_GET else reason
               for name, reason in skipped.items()}

    cpu = cpu_model()
    print(f"{cpu}; one core ({'core ' + str(core) if core is not None else 'not pinned'}), "
          f"one system at a time, random actions; {args.rounds} rounds of about "
          f"{args.round_seconds:g} s per system, the order rotating")
    print(f"firmware and link modules: {compiled.state()}")
    print_table({LABELS[name]: row for name, row in rows.items()}, COLUMNS, name_width=30)
    for name, ratio in ratios.items():
        print(f"{name}: {ratio:.2f} (median over the rounds of each round's ratio)")
    for name, message in missing.items():
        print(f"{LABELS[name]}: not measured: {message}")
    figures = {"cpu": cpu, "core": core, "rounds": args.rounds,
               "round_seconds": args.round_seconds, "python": sys.version.split()[0],
               "compiled": str(compiled.state()),
               "systems": rows, "ratios": ratios, "missing": missing}
    write_json(args.json, figures)
    return figures


if __name__ == "__main__":
    cli.run(main)
