"""Evaluates a study's bags with comfort_eval.evaluate, each against the passive run of the
same road and seed (the pair behind every paired change of av).

A result is the evaluator's run record (the design's JSON) plus the study's own fields:
`run`, `scenario`, `preset`, `hardware`, `seed`. `change_pct` of the passive benchmark is 0 by
definition (its own av against itself).

`cases(results)` groups the results by (scenario, preset) over the seeds: av, the change of av
(the mean of the per-seed paired changes with its t-interval, `comfort_eval.stats`) and the max
damper force, each as an `Interval` with n.
"""

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from comfort_eval.evaluate import evaluate_bag
from comfort_eval.stats import PAIRED_CHANGE, Interval, mean_ci

from .plan import BENCHMARK, Run

DURATION_TOL_S = 0.05  # s, a bag must span its planned duration to this tolerance


def _evaluate(args):
    bag, baseline_av = args
    return evaluate_bag(str(bag), baseline_av=baseline_av)


def _pairs(runs: list[Run]) -> tuple[list[Run], list[Run]]:
    """(the passive run of every (scenario, seed), the other runs); ValueError when a
    (scenario, seed) lacks its passive run."""
    by_road: dict[tuple, list[Run]] = {}
    for r in runs:
        by_road.setdefault((r.scenario, r.seed), []).append(r)
    missing = [f"{s} seed {seed}" for (s, seed), rs in by_road.items()
               if BENCHMARK not in {r.controller for r in rs}]
    if missing:
        raise ValueError(f"no {BENCHMARK} benchmark run for {', '.join(missing)}")
    base_runs = [next(r for r in rs if r.controller == BENCHMARK) for rs in by_road.values()]
    return base_runs, [r for r in runs if r.controller != BENCHMARK]


def evaluate_study(runs: list[Run], study_dir: Path, jobs: int = 2) -> list[dict]:
    """One result per run, in the order of `runs`, from the bags in `study_dir`. Every
    (scenario, seed) needs its passive run."""
    base_runs, others = _pairs(runs)
    absent = [r.name for r in runs if not (study_dir / r.name / "metadata.yaml").is_file()]
    if absent:
        raise ValueError(f"{len(absent)} run(s) not recorded in {study_dir}: "
                         f"{', '.join(absent)} (run the study without --report-only)")
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        bases = list(pool.map(_evaluate, [(study_dir / r.name, None) for r in base_runs]))
        base_av = {(r.scenario, r.seed): b["av"] for r, b in zip(base_runs, bases, strict=True)}
        evaluated = list(pool.map(
            _evaluate, [(study_dir / r.name, base_av[r.scenario, r.seed]) for r in others]))
    return study_results(runs, base_runs + others, bases + evaluated)


def simulate_study(runs: list[Run], study_dir: Path, jobs: int = 2) -> list[dict]:
    """The results `evaluate_study` gives for the graph's bags of `runs`, from the offline
    twin (cabrig_study.engine; no bags): the same cases, the same records."""
    from .engine import Case, simulate

    base_runs, others = _pairs(runs)

    def cases(rs):
        return [Case(r.scenario, r.controller, seed=r.seed, duration=r.duration_s,
                     hardware=r.hardware, name=r.name) for r in rs]

    bases = simulate(cases(base_runs), workers=jobs)
    base_av = {(r.scenario, r.seed): b["av"] for r, b in zip(base_runs, bases, strict=True)}
    evaluated = simulate(cases(others), workers=jobs,
                         baseline_av=[base_av[r.scenario, r.seed] for r in others])
    for r, rec in zip(base_runs + others, bases + evaluated, strict=True):
        rec["bag"] = str(study_dir / r.name)   # where the graph's bag of the run would be
    return study_results(runs, base_runs + others, bases + evaluated)


def study_results(runs: list[Run], evaluated_runs: list[Run], records: list[dict]) -> list[dict]:
    """The study's results in the order of `runs` from the evaluator's records of
    `evaluated_runs`; ValueError for a run shorter or longer than planned."""
    by_name = {r.name: rec for r, rec in zip(evaluated_runs, records, strict=True)}
    short = [f"{r.name} ({by_name[r.name]['duration_s']:.3f} s)" for r in runs
             if abs(by_name[r.name]["duration_s"] - r.duration_s) > DURATION_TOL_S]
    if short:
        raise ValueError(f"bags not of their planned duration (run them again): "
                         f"{', '.join(short)}")
    results = []
    for r in runs:
        rec = dict(by_name[r.name])
        if r.controller == BENCHMARK:
            rec["change_pct"] = 100.0 * (rec["av"] / rec["av"] - 1.0)
        rec.update(run=r.name, scenario=r.scenario, preset=r.controller, hardware=r.hardware,
                   seed=r.seed)
        results.append(rec)
    return results


@dataclass
class Case:
    """One (scenario, preset) over its seeds: the run records and their statistics."""

    scenario: str
    preset: str
    hardware: str
    records: dict = field(default_factory=dict)  # {seed: result}
    av: Interval | None = None
    change: Interval | None = None  # % against passive, paired by seed
    max_force_kn: Interval | None = None

    @property
    def seeds(self) -> list:
        return list(self.records)

    def changes(self) -> dict:
        """{seed: change_pct}."""
        return {s: r["change_pct"] for s, r in self.records.items()}


def max_force_kn(rec):
    """The largest |damper force| of a run record, kN (None without the topic)."""
    d = rec.get("damper") or {}
    return None if d.get("max_force_n") is None else d["max_force_n"] / 1e3


def cases(results: list[dict]) -> dict[tuple[str, str], Case]:
    """{(scenario, preset): Case} in the order of first appearance; raises StatsError
    (a ValueError) naming the case for a missing/NaN av or change."""
    out: dict[tuple[str, str], Case] = {}
    for r in results:
        c = out.setdefault((r["scenario"], r["preset"]),
                           Case(r["scenario"], r["preset"], r.get("hardware")))
        seed = r.get("seed")
        if seed in c.records:
            raise ValueError(f"{r['scenario']} {r['preset']}: two results of seed {seed}")
        c.records[seed] = r
    for c in out.values():
        what = f"{c.scenario} {c.preset}"
        recs = list(c.records.values())
        c.av = mean_ci([r["av"] for r in recs], what=f"{what}: av")
        c.change = mean_ci([r.get("change_pct") for r in recs], what=f"{what}: change of av",
                           method=PAIRED_CHANGE)
        forces = [max_force_kn(r) for r in recs]
        c.max_force_kn = (None if None in forces else
                          mean_ci(forces, what=f"{what}: max damper force"))
    return out
