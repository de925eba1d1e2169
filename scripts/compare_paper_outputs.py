"""Compare two ``balsi paper`` output folders: every number of the first summary.json
equal in the second (to 1e-12, relative and absolute), and the same set of figures.

Usage: python scripts/compare_paper_outputs.py BEFORE_DIR AFTER_DIR [--tol 1e-12]

Keys present only in AFTER (new provenance records) are listed but not compared; a key of
BEFORE missing in AFTER, a changed string or a number off by more than the tolerance fails.
Exit status 0 when the outputs agree, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any


def compare(before: Any, after: Any, path: str, tol: float, problems: list[str], counter: list[int]) -> None:
    if isinstance(before, dict):
        if not isinstance(after, dict):
            problems.append(f"{path}: was a table, now {type(after).__name__}")
            return
        for key, value in before.items():
            if key not in after:
                problems.append(f"{path}.{key}: missing after")
            else:
                compare(value, after[key], f"{path}.{key}", tol, problems, counter)
        return
    if isinstance(before, list):
        if not isinstance(after, list) or len(after) != len(before):
            problems.append(f"{path}: list of {len(before)} became {after!r:.80}")
            return
        for i, (b, a) in enumerate(zip(before, after)):
            compare(b, a, f"{path}[{i}]", tol, problems, counter)
        return
    if isinstance(before, bool) or before is None or isinstance(before, str):
        if before != after:
            problems.append(f"{path}: {before!r} became {after!r}")
        return
    if isinstance(before, (int, float)):
        counter[0] += 1
        if not isinstance(after, (int, float)) or isinstance(after, bool):
            problems.append(f"{path}: {before!r} became {after!r}")
        elif not (math.isclose(before, after, rel_tol=tol, abs_tol=tol)):
            problems.append(f"{path}: {before!r} became {after!r} (diff {abs(before - after):.3g})")
        return
    problems.append(f"{path}: unexpected value {before!r}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--tol", type=float, default=1e-12)
    args = parser.parse_args(argv)
    b = json.loads((args.before / "summary.json").read_text())
    a = json.loads((args.after / "summary.json").read_text())
    problems: list[str] = []
    counter = [0]
    # The figure list is compared as a set below, the settings' solver dict key by key above.
    compare({k: v for k, v in b.items() if k != "figures"}, a, "summary", args.tol, problems, counter)
    figs_b = {p.name for p in args.before.glob("*.png")}
    figs_a = {p.name for p in args.after.glob("*.png")}
    if figs_b != figs_a or set(b["figures"]) != set(a["figures"]):
        problems.append(f"figures: {sorted(figs_b)} became {sorted(figs_a)}")
    new_keys = sorted(set(a) - set(b))
    print(f"compared {counter[0]} numbers of {args.before}/summary.json (tolerance {args.tol:g}); "
          f"{len(figs_a)} figures; keys new in {args.after.name}: {new_keys}")
    for p in problems:
        print("DIFFERENT:", p)
    print("same" if not problems else f"{len(problems)} differences")
    return 0 if not problems else 1


if __name__ == "__main__":
    sys.exit(main())
