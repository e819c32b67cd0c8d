"""Run the paper's Section 4 moves under each link and vision fault (issue 9) and write the
table into docs/reliability.md (between its markers) or print it.

    python -m ubot_cli.fault_table [--tries 20] [--seed 0] [--vision ssl] [--write]
"""

from __future__ import annotations

import re
import time
from pathlib import Path

from ubot_cli import cli
from ubot_env.faults import fault_catalogue, markdown_table, run_fault
from ubot_env.vision import VISION_PROFILES

DOC = Path(__file__).resolve().parents[1] / "docs" / "reliability.md"
BEGIN, END = "<!-- fault table begin -->", "<!-- fault table end -->"


def main(argv: list[str] | None = None) -> None:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=cli.positive_int, default=20,
                        help="tries per move (paper: 20)")
    parser.add_argument("--seed", type=cli.non_negative_int, default=0)
    parser.add_argument("--vision", default="ssl", choices=sorted(VISION_PROFILES),
                        help="base vision profile")
    parser.add_argument("--write", action="store_true",
                        help=f"replace the table in {DOC.name} instead of printing only")
    args = parser.parse_args(argv)
    begin, end = _markers(args.vision)
    if args.write:  # the table's place must be there before the faults are run
        problem = cli.output_problem(DOC)
        if problem is None and not _block(begin, end).search(DOC.read_text()):
            problem = f"{DOC} has no {begin} ... {end} block to replace"
        if problem:
            parser.error(f"--write: {problem}")
    start = time.perf_counter()
    results = []
    for fault in fault_catalogue(args.vision):
        print(f"{fault.name} ...", flush=True)
        results.append(run_fault(fault, tries=args.tries, seed=args.seed))
    table = (f"{args.vision} vision, {args.tries} tries per move, seed {args.seed}:\n\n"
             + markdown_table(results))
    print()
    print(table)
    if args.write:
        block = f"{begin}\n{table}\n{end}"
        cli.write_atomically(DOC, _block(begin, end).sub(lambda _: block, DOC.read_text()))
        print(f"\nwrote {DOC}")
    print(f"({time.perf_counter() - start:.0f} s)")


def _markers(vision: str) -> tuple[str, str]:
    """The markers of the table's block in the doc: lab vision has a second block of its own."""
    if vision == "lab":
        return BEGIN.replace("begin", "lab begin"), END.replace("end", "lab end")
    return BEGIN, END


def _block(begin: str, end: str) -> re.Pattern:
    return re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)


if __name__ == "__main__":
    cli.run(main)
