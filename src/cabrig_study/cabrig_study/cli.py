"""cabrig_study (./run.sh): the comparison study with the thesis, through the real node graph.

Runs every run of the study through the graph launcher (cabrig_study.launch, as
scripts/rig.sh does; lockstep, two at a time by default) into
`<out>/<study>/<scenario>__<preset>__s<seed>/`, evaluates the bags with comfort_eval.evaluate
and writes `<out>/<study>/report/` (report.md, results.json, PNG plots). `--engine offline`
runs the same cases through the offline twin (cabrig_study.engine) instead: the same results,
in a fraction of the time, without bags.
"""

import argparse
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from cab_controller.presets import PRESETS
from comfort_eval.evaluate import EvalError
from road_rig.scenarios import ROAD_MAPPING

from . import plan
from .report import comfort_table, write_report
from .results import evaluate_study, simulate_study
from .runner import run_all

DESCRIPTION = __doc__.split("\n\n")[0]
EPILOG = """studies:
  default   the less and badly maintained roads (20 s at 70 km/h each) with the passive
            benchmark and the best preset of each of the thesis's five control systems
            (Figure 6.1: skyhook_active_c20, skyhook_semi_c5, modal_active_h100_r50_p100,
            modal_semi_h10_r10_p5, lqr_q10): 12 runs per seed, 48 with the default 4 seeds
  --full    the thesis's matrix: every subcase of Tables 4.1-4.5 on both roads (36 runs per
            seed), the handling subcases on lane_change_1s and lane_change_3s, Case 6 (Table
            4.6) on the long dip (35 runs, deterministic: first seed only): 179 runs with 4 seeds
  --beyond  the laws beyond the thesis (cabrig_study.beyond; its own options: --beyond --help):
            the thesis's law on ideal and on realistic hardware, the tuned presets, offline
seeds: the random roads (less, badly) run every controller on each seed (--seeds N: N seeds from
--seed; or --seed-list); each controller run is compared with the passive run of the same road
and seed, and the report gives means with 95 % confidence intervals over the seeds. The lane
changes and the long dip (flat road) do not depend on the seed and run once, on the first seed.
Runs already recorded in the study directory are kept (use --rerun to record them anew)."""


def _list(text):
    return [x for x in text.split(",") if x]


def _seeds(text):
    try:
        seeds = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a comma list of integers: {text!r}") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"need distinct integers >= 0, got {text!r}")
    return seeds


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cabrig_study", description=DESCRIPTION, epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--full", action="store_true", help="the thesis's whole matrix (Cases 1-6)")
    p.add_argument("--name", help="study name = directory under --out (default: default/full)")
    p.add_argument("--out", type=Path, default=Path("bags"),
                   help="where studies go (default: ./bags; ./run.sh runs in the checkout)")
    p.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2)")
    p.add_argument("--seed", type=int, default=None,
                   help="first road seed (default 1); the deterministic scenarios use it")
    p.add_argument("--seeds", type=int, default=None, metavar="N",
                   help=f"seeds per random road: --seed, --seed + 1, ... (default "
                   f"{plan.DEFAULT_SEEDS})")
    p.add_argument("--seed-list", type=_seeds, metavar="S1,S2,...",
                   help="explicit seeds instead of --seed/--seeds (the first one is --seed)")
    p.add_argument("--duration", type=float,
                   help="simulated s of every run (default: the thesis's 20/10/5 s)")
    p.add_argument("--roads", type=_list, help="comma list of comfort roads (default less,badly)")
    p.add_argument("--controllers", type=_list,
                   help="comma list of presets instead of the default's (passive is always run)")
    p.add_argument("--engine", choices=("graph", "offline"), default="graph",
                   help="graph (default): every run through scripts/rig.sh and its bag; "
                   "offline: the same runs through the offline twin (cabrig_study.engine), "
                   "the same results, no bags")
    p.add_argument("--rerun", action="store_true", help="record every run anew")
    p.add_argument("--report-only", action="store_true",
                   help="only evaluate the recorded bags and write the report")
    return p


def seeds(a) -> tuple[int, ...]:
    """The study's seeds from --seed/--seeds/--seed-list (ValueError on a conflict)."""
    if a.seed_list is not None:
        if a.seed is not None or a.seeds is not None:
            raise ValueError("--seed-list gives the seeds; do not combine it with --seed/--seeds")
        return tuple(a.seed_list)
    return plan.seed_list(1 if a.seed is None else a.seed,
                          plan.DEFAULT_SEEDS if a.seeds is None else a.seeds)


def build_runs(a) -> list[plan.Run]:
    s = seeds(a)
    if a.full:
        if a.roads or a.controllers:
            raise ValueError("--full runs the thesis's matrix; --roads/--controllers do not apply")
        return plan.full_study(s, a.duration)
    for c in a.controllers or []:
        if c not in PRESETS:
            raise ValueError(f"unknown controller preset {c!r}; valid: {', '.join(PRESETS)}")
    for r in a.roads or []:
        if r not in plan.ROADS:
            raise ValueError(f"unknown road {r!r}; valid: {', '.join(plan.ROADS)}")
    return plan.default_study(s, a.duration, a.roads or plan.ROADS, a.controllers)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--beyond" in argv:  # the study beyond the thesis (its own options, --beyond --help)
        from . import beyond

        return beyond.main([x for x in argv if x != "--beyond"])
    a = parser().parse_args(argv)
    try:
        runs = build_runs(a)
        if a.jobs < 1:
            raise ValueError("--jobs must be >= 1")
        if a.duration is not None and not a.duration > 0:
            raise ValueError("--duration must be > 0")
        if a.engine == "offline" and (a.report_only or a.rerun):
            raise ValueError("--report-only and --rerun are for the graph's bags; the offline "
                             "engine records none")
    except ValueError as exc:
        print(f"cabrig_study: error: {exc}", file=sys.stderr)
        return 2
    name = a.name or ("full" if a.full else "default")
    study_dir = a.out / name
    study_dir.mkdir(parents=True, exist_ok=True)
    sim_s = sum(r.duration_s for r in runs)
    print(f"study {name}: {len(runs)} runs, {sim_s:g} s of simulated road, {a.jobs} at a time, "
          f"into {study_dir}", flush=True)
    t0 = time.monotonic()
    walls = {}
    try:
        if a.engine == "offline":
            results = simulate_study(runs, study_dir, jobs=a.jobs)
        else:
            if not a.report_only:
                walls = run_all(runs, study_dir, jobs=a.jobs, rerun=a.rerun)
            print("study: evaluating the bags", flush=True)
            results = evaluate_study(runs, study_dir, jobs=a.jobs)
        run_s = time.monotonic() - t0
    except (RuntimeError, ValueError, OSError, EvalError) as exc:
        print(f"cabrig_study: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("cabrig_study: interrupted (recorded runs are kept)", file=sys.stderr)
        return 130
    for r in results:
        r["wall_s"] = walls.get(r["run"])
    notes = [
        f"Study `{name}`, {datetime.now(UTC):%Y-%m-%d %H:%M} UTC: {len(runs)} runs "
        f"({sim_s:g} s of simulated road; seeds {', '.join(map(str, seeds(a)))} on the random "
        "roads, the first on the deterministic scenarios) "
        + (f"through the offline twin (cabrig_study.engine, the node graph's lockstep protocol "
           f"in process), {run_s:.0f} s wall ({sim_s / max(run_s, 1e-9):.0f}x real time)."
           if a.engine == "offline" else
           f"through the cabrig node graph in lockstep (scripts/rig.sh), {a.jobs} at a time"
           + (f"; recording {run_s:.0f} s wall ({sim_s / run_s:.2f}x real time overall)."
              if walls and run_s > 0 else "; report from the recorded bags.")),
        "",
        "The thesis simulated a full Adams/Car truck with FTire tyres, a flexible frame, cab "
        "bushings and lateral dampers; cabrig's truck is a smaller multi-body model with "
        "those load paths (rigid cab on bushings, links, lateral dampers and stabiliser, the "
        "frame's first bending and torsion modes; docs/cab_plant.md) and its roads are ISO "
        "8608 profiles: "
        + ", ".join(f"{road} = class {cls}" for road, cls in ROAD_MAPPING.items())
        + " levels fitted to the thesis's actuator forces (docs/road_rig.md). Absolute "
        "numbers are therefore not expected to match; the "
        "findings below check the trends, each decided from the measured numbers: on the 95 % "
        "confidence intervals over the seeds (reproduced when the whole interval meets the "
        "criterion, not reproduced when it wholly fails it, inconclusive when it straddles it "
        "or a case has one seed).",
    ]
    try:
        path, rows, findings = write_report(
            results, study_dir, f"cabrig study `{name}` vs Ekberg & Hansson (2015)", notes)
    except ValueError as exc:  # stats.StatsError: a NaN/missing value in a case
        print(f"cabrig_study: error: {exc}", file=sys.stderr)
        return 1
    print(comfort_table(rows))
    for f in findings:
        print(f"{f.status:>15}: {f.claim}")
    print(f"study: report {path} ({time.monotonic() - t0:.0f} s in all)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
