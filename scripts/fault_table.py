"""Run the paper's Section 4 moves under each link and vision fault (issue 9) and write the
table into docs/reliability.md (between its markers) or print it.

    python -m scripts.fault_table [--tries 20] [--seed 0] [--vision ssl] [--write]
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

from ubot_env.faults import fault_catalogue, markdown_table, run_fault

DOC = Path(__file__).resolve().parents[1] / "docs" / "reliability.md"
BEGIN, END = "<!-- fault table begin -->", "<!-- fault table end -->"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=int, default=20, help="tries per move (paper: 20)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--vision", default="ssl", help="base vision profile (ssl, lab)")
    parser.add_argument("--write", action="store_true",
                        help=f"replace the table in {DOC.name} instead of printing only")
    args = parser.parse_args(argv)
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
        text = DOC.read_text()
        block = f"{BEGIN}\n{table}\n{END}"
        pattern = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END), re.S)
        if args.vision == "lab":  # a second block of its own
            pattern = re.compile(re.escape(BEGIN.replace("begin", "lab begin")) + r".*?"
                                 + re.escape(END.replace("end", "lab end")), re.S)
            block = block.replace(BEGIN, BEGIN.replace("begin", "lab begin")).replace(
                END, END.replace("end", "lab end"))
        DOC.write_text(pattern.sub(lambda _: block, text))
        print(f"\nwrote {DOC}")
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
