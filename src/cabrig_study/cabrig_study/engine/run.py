"""simulate(): many cases, on all cores, each evaluated (and optionally written as a bag)."""

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from comfort_eval.evaluate import evaluate_run, run_from_arrays

from .batch import batchable, group_key, run_batch
from .case import Case, check_cases
from .loop import run_case
from .topics import evaluate_recording

BATCH = 128  # variants a process steps at once (memory: about 3 MB per variant and 20 s)


def _one(args) -> dict:
    case, bag_dir, baseline_av = args
    rec = run_case(case)
    bag = case.label
    if bag_dir is not None:
        from .bag import write_bag
        bag = str(Path(bag_dir) / case.label)
        write_bag(rec, bag)
    return evaluate_recording(rec, bag, baseline_av)


def _single(args) -> list[dict]:
    return [_one(args)]


def _batch(args) -> list[dict]:
    cases, baselines, threads = args
    if threads:
        import numba
        numba.set_num_threads(threads)
    return [evaluate_run(run_from_arrays(c.label, d, [(0, c.preset)]), b)
            for c, d, b in zip(cases, run_batch(cases), baselines, strict=True)]


def _plan(cases: list[Case], baselines: list, bag_dir, workers: int) -> list[tuple]:
    """Jobs: (indices, function, argument): batched groups (without bags) split into at least
    `workers` parts, the rest one case per job."""
    groups: dict = {}
    single = []
    for i, c in enumerate(cases):
        if bag_dir is None and batchable(c):
            groups.setdefault(group_key(c), []).append(i)
        else:
            single.append(i)
    jobs = []
    threads = 1 if workers > 1 else 0
    for idx in groups.values():
        parts = max(-(-len(idx) // BATCH), min(workers, len(idx)))
        for part in (idx[j::parts] for j in range(parts)):
            jobs.append((part, _batch, ([cases[i] for i in part], [baselines[i] for i in part],
                                        threads)))
    jobs += [([i], _single, (cases[i], bag_dir, baselines[i])) for i in single]
    return jobs


def simulate(cases, *, workers: int | None = None, progress: bool = True, bag_dir=None,
             baseline_av=None) -> list[dict]:
    """Run every Case; per case the `runs[]` record of `comfort_eval report --json` (same keys,
    same numbers as for the graph's bag of that case; "bag" = the bag written under `bag_dir`,
    else the case's label). workers: processes (default: one per core, at most one per case;
    1 = in this process). progress: a line per finished case on stderr. baseline_av: the av
    that `change_pct` refers to (None: null, as without --baseline), one for all cases or a
    sequence of one per case."""
    cases = check_cases(cases)
    if baseline_av is None or isinstance(baseline_av, (int, float)):
        baseline_av = [baseline_av] * len(cases)
    baseline_av = list(baseline_av)
    if len(baseline_av) != len(cases):
        raise ValueError(f"{len(baseline_av)} baseline_av values for {len(cases)} cases")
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
    jobs = _plan(cases, baseline_av, bag_dir, workers)
    t0 = time.monotonic()
    results: list = [None] * len(cases)
    finished = 0

    def done(idx, records):
        nonlocal finished
        for i, rec in zip(idx, records, strict=True):
            results[i] = rec
        finished += len(idx)
        if progress:
            last = cases[idx[-1]]
            print(f"engine: {finished}/{len(cases)} {last.label}: av {records[-1]['av']:.4f} "
                  f"m/s^2 ({time.monotonic() - t0:.1f} s wall)", file=sys.stderr, flush=True)

    if workers == 1 or len(jobs) == 1:
        for idx, fn, arg in jobs:
            done(idx, fn(arg))
    else:
        # spawn: the compiled kernels' OpenMP threads (outputs_parallel) forbid fork
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
            futures = [(idx, pool.submit(_call, fn, arg)) for idx, fn, arg in jobs]
            for idx, fut in futures:
                done(idx, fut.result())
    return results


def _call(fn, arg):
    return fn(arg)
