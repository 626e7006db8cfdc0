"""simulate(): many cases, on all cores, each evaluated (and optionally written as a bag).

Batched cases (engine.batch) run in threads of the calling process: the compiled loop and the
readings release the GIL, and no process has to start (a spawned one takes 2-3 s of CPU to
import and load the kernels); the per-step protocol loop (Python) runs in processes."""

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from comfort_eval.evaluate import evaluate_run, run_from_arrays

from .batch import Shared, batchable, group_key, run_batch
from .case import Case, check_cases
from .loop import run_case
from .topics import evaluate_recording

BATCH = 32  # variants a thread steps at once (memory: about 4 MB per variant and 20 s)


def _one(args) -> dict:
    case, bag_dir, baseline_av = args
    rec = run_case(case)
    bag = case.label
    if bag_dir is not None:
        from .bag import write_bag
        bag = str(Path(bag_dir) / case.label)
        write_bag(rec, bag)
    return evaluate_recording(rec, bag, baseline_av)


def _batch(cases: list[Case], baselines: list, shared: Shared) -> list[dict]:
    return [evaluate_run(run_from_arrays(c.label, d, [(0, c.preset)]), b)
            for c, d, b in zip(cases, run_batch(cases, shared), baselines, strict=True)]


def _plan(cases: list[Case], bag_dir, workers: int) -> tuple[list, list]:
    """(parts, single): the batched groups (without bags) in parts of at most BATCH cases,
    each group in at least `workers` parts; the indices of the rest (one case per job)."""
    groups: dict = {}
    single = []
    for i, c in enumerate(cases):
        if bag_dir is None and batchable(c):
            groups.setdefault(group_key(c), []).append(i)
        else:
            single.append(i)
    parts = []
    for idx in groups.values():
        n = max(-(-len(idx) // BATCH), min(workers, len(idx)))
        parts += [idx[j::n] for j in range(n)]
    return parts, single


def simulate(cases, *, workers: int | None = None, progress: bool = True, bag_dir=None,
             baseline_av=None) -> list[dict]:
    """Run every Case; per case the `runs[]` record of `comfort_eval report --json` (same keys,
    same numbers as for the graph's bag of that case; "bag" = the bag written under `bag_dir`,
    else the case's label). workers: cores used (default: one per core, at most one per
    case; 1 = this thread alone): the batched cases run in as many threads of this process,
    the others (the protocol loop, bags) in as many spawned processes, one after the other
    (no more busy threads than workers). progress: a line per finished case on stderr.
    baseline_av: the av that `change_pct` refers to (None: null, as without --baseline), one
    for all cases or a sequence of one per case."""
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
    parts, single = _plan(cases, bag_dir, workers)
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

    jobs = [([i], (cases[i], bag_dir, baseline_av[i])) for i in single]
    if workers == 1 or len(jobs) == 1:
        for idx, arg in jobs:
            done(idx, [_one(arg)])
    elif jobs:
        # spawn: the model's parallel kernels (OpenMP threads) forbid fork
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs)),
                                 mp_context=get_context("spawn")) as pool:
            for (idx, _), rec in zip(jobs, pool.map(_one, [a for _, a in jobs]), strict=True):
                done(idx, [rec])
    # the batches in threads of this process: the compiled loop and readings release the GIL
    shared = Shared()
    jobs = [(idx, [cases[i] for i in idx], [baseline_av[i] for i in idx]) for idx in parts]
    if workers == 1 or len(jobs) == 1:
        for idx, cs, bs in jobs:
            done(idx, _batch(cs, bs, shared))
        return results
    with ThreadPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
        futures = [(idx, pool.submit(_batch, cs, bs, shared)) for idx, cs, bs in jobs]
        for idx, fut in futures:
            done(idx, fut.result())
    return results
