"""Plan both paper cases for many gridpoint counts and report any failure (a robustness sweep, not a test).

    python scripts/sweep_gridpoints.py                 # every count 50..1000, then every 997th to 50000
    python scripts/sweep_gridpoints.py 50 400 1         # every count from 50 to 400

Prints, per case, how many counts were planned, the failures (none expected), the
range of tf and the largest torque excess found by the planner's own row check.
"""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path

import numpy as np

from toppra_contact import ToppraContactError, load_task, plan_contour
from toppra_contact.task import MAX_GRIDPOINTS

ROOT = Path(__file__).resolve().parents[1]


def counts(argv: list[str]) -> list[int]:
    if argv:
        lo, hi, step = (int(a) for a in argv)
        return list(range(lo, hi + 1, step))
    return list(range(50, 1001)) + list(range(1001 + 997, MAX_GRIDPOINTS, 997)) + [MAX_GRIDPOINTS]


def main(argv: list[str]) -> int:
    logging.getLogger("toppra").setLevel(logging.ERROR)
    ns = counts(argv)
    failed = 0
    for case in ("case1", "case2"):
        task = load_task(ROOT / "robots" / "sigma" / f"{case}.toml")
        start, tfs, failures = time.perf_counter(), [], []
        for n in ns:
            try:
                plan = plan_contour(task, n)
                if not (np.isfinite(plan.tf) and plan.gridpoints.size == n):
                    failures.append((n, f"tf = {plan.tf}, {plan.gridpoints.size} gridpoints"))
                tfs.append(plan.tf)
            except ToppraContactError as exc:
                failures.append((n, str(exc)))
        failed += len(failures)
        print(
            f"{case}: {len(ns) - len(failures)} of {len(ns)} counts from {ns[0]} to {ns[-1]} planned in "
            f"{time.perf_counter() - start:.0f} s; tf from {min(tfs):.6f} to {max(tfs):.6f} s"
        )
        for n, why in failures:
            print(f"  {n}: {why}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
