"""simulate(): many cases, on all cores, each evaluated (and optionally written as a bag)."""

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from .case import Case, check_cases
from .loop import run_case
from .topics import evaluate_recording


def _one(args) -> dict:
    case, bag_dir, baseline_av = args
    rec = run_case(case)
    bag = case.label
    if bag_dir is not None:
        from .bag import write_bag
        bag = str(Path(bag_dir) / case.label)
        write_bag(rec, bag)
    return evaluate_recording(rec, bag, baseline_av)


def simulate(cases, *, workers: int | None = None, progress: bool = True, bag_dir=None,
             baseline_av: float | None = None) -> list[dict]:
    """Run every Case; per case the `runs[]` record of `comfort_eval report --json` (same keys,
    same numbers as for the graph's bag of that case; "bag" = the bag written under `bag_dir`,
    else the case's label). workers: processes (default: one per core, at most one per case;
    1 = in this process). progress: a line per finished case on stderr. baseline_av: the av
    that `change_pct` refers to (None: null, as without --baseline)."""
    cases = check_cases(cases)
    if bag_dir is not None:
        taken = [c.label for c in cases]
        if len(set(taken)) != len(taken):
            raise ValueError("cases with the same label cannot share bag_dir; give them names")
        present = [n for n in taken if (Path(bag_dir) / n).exists()]
        if present:
            raise ValueError(f"bags exist already in {bag_dir}: {', '.join(present[:5])}")
    if workers is None:
        workers = min(len(cases), os.cpu_count() or 1)
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers = {workers!r} must be an integer >= 1")
    jobs = [(c, bag_dir, baseline_av) for c in cases]
    t0 = time.monotonic()
    results = []

    def done(rec, case: Case):
        results.append(rec)
        if progress:
            wall = time.monotonic() - t0
            print(f"engine: {len(results)}/{len(cases)} {case.label}: av {rec['av']:.4f} m/s^2 "
                  f"({wall:.1f} s wall)", file=sys.stderr, flush=True)

    if workers == 1 or len(cases) == 1:
        for job in jobs:
            done(_one(job), job[0])
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for job, rec in zip(jobs, pool.map(_one, jobs), strict=True):
                done(rec, job[0])
    return results
