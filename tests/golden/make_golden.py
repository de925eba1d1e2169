"""Write the golden runs of ``tests/golden/``: ``PYTHONPATH=src python tests/golden/make_golden.py [CASE ...]``.

Each case (``support.golden_cases.CASES``; all of them without arguments) is run on the Python
backend, which is stored, and on the compiled backend, which must already agree with it to
the test's tolerances: a case whose backends disagree is not written (the settings of the
case have to change instead). Each file is written atomically; the script prints what it
wrote and the worst difference of the compiled run in units of each tolerance.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from contextlib import nullcontext
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # tests/, for `support`

from support.golden import GOLDEN_DIR, GoldenMismatch, compare, encode, load, record, save
from support.golden_cases import CASES, fmu_folder, run_case


def source() -> dict[str, object]:
    """The last commit that changed src/ and whether src/ has changes beyond it (git's answer)."""
    root = Path(__file__).resolve().parents[2]

    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, check=True).stdout.strip()

    try:
        return {"src_commit": git("log", "-1", "--format=%H", "--", "src"),
                "src_modified": bool(git("status", "--porcelain", "--", "src"))}
    except (OSError, subprocess.CalledProcessError) as exc:
        return {"src_commit": None, "error": str(exc)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="*", metavar="CASE", help=f"cases to write (default: all of {sorted(CASES)})")
    args = parser.parse_args(argv)
    unknown = [c for c in args.cases if c not in CASES]
    if unknown:
        parser.error(f"CASE: expected one of {sorted(CASES)}, got {unknown}")
    names = args.cases or list(CASES)
    failed = []
    origin = source()
    needs_ball = any(CASES[n].scenario is None for n in names)
    with fmu_folder(None) if needs_ball else nullcontext(None) as fmus:
        for name in names:
            case = CASES[name]
            reason = case.available()
            if reason:
                print(f"{name}: skipped ({reason})")
                failed.append(name)
                continue
            t0 = time.perf_counter()
            res, settings = run_case(case, "python", fmus)
            comp, csettings = run_case(case, "compiled", fmus)
            data = record(name, case.why, res, {**settings, "compiled_backend_ran": csettings["backend_ran"]},
                          case.x_thin, origin)
            path = GOLDEN_DIR / f"{name}.npz"
            golden = load(encode(data))  # compared through the stored form itself
            try:
                worst = compare(golden, comp, f"{name} (compiled backend, {csettings['backend_ran']} ran)")
            except GoldenMismatch as exc:
                print(f"{name}: NOT written, the backends disagree:\n{exc}")
                failed.append(name)
                continue
            size = save(path, data)
            ratios = ", ".join(f"{k} {v:.3g}" for k, v in sorted(worst.items()))
            print(f"{name}: wrote {path} ({size / 1024:.1f} kB, {len(res.events)} events, {data['t'].size} samples, "
                  f"{time.perf_counter() - t0:.1f} s); compiled ran {csettings['backend_ran']}, "
                  f"worst difference / tolerance: {ratios}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
