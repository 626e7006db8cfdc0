"""cabrig_sweep: a grid of offline runs (presets x gains x roads x speeds x hardware, each on
every seed, plus the passive runs of the same roads and seeds) with a results table and plots.

    cabrig_sweep --preset skyhook_semi_c5 --gain c_sky=1000:20000:8 --road less badly \\
        --seeds 4 --out sweeps/c_sky

writes to --out: runs.jsonl (every finished run, appended as it finishes), results.csv (one row
per grid point: mean av and Δav against passive with 95 % intervals, peaks), runs.csv (one row
per run), results.json (grid, points, runs), delta_av_<preset>_<gain>.png and pareto.png. The same
command again resumes: stored runs are not run again (an interruption loses only runs in
progress). Exit status: 0 done, 2 invalid grid (nothing ran), 130 interrupted.
"""

import argparse
import sys
from pathlib import Path

from . import sweep_plots, sweep_table
from .grid import GridError, load_spec, make_grid, parse_assignment
from .offline import at_least_one
from .runstore import RunStore, run_all


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cabrig_sweep", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    p.add_argument("--grid", metavar="FILE", help="YAML grid file (keys: presets, gains, roads, "
                   "seeds, first_seed, speeds, hardware, duration); options below override it")
    p.add_argument("--preset", action="append", metavar="NAME", help="controller preset "
                   "(repeatable)")
    p.add_argument("--gain", action="append", metavar="NAME=VALUES", help="gain values: "
                   "LO:HI:N, LO:HI:N:log, A,B,C or X, SI units (repeatable; the grid is the "
                   "product)")
    p.add_argument("--road", nargs="+", metavar="S", help="scenarios (e.g. less badly)")
    p.add_argument("--seeds", type=at_least_one, metavar="N", help="seeds per point (default 4)")
    p.add_argument("--first-seed", type=int, metavar="N", help="first seed (default 1)")
    p.add_argument("--speed", nargs="+", type=float, metavar="V", help="speeds, m/s (default: "
                   "the scenario's)")
    p.add_argument("--hardware", nargs="+", metavar="H", help="damper hardware H or FRONT/REAR "
                   "(default: rig.sh's for the preset: the realistic semi_active or active)")
    p.add_argument("--duration", type=float, metavar="S", help="simulated s per run (default 20)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (resumes)")
    p.add_argument("--workers", type=at_least_one, metavar="N", help="processes (default: cores)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def spec_of(args) -> dict:
    """The grid keys: the YAML file's, overridden by the options given."""
    spec = load_spec(args.grid) if args.grid else {}
    if args.gain:
        try:
            spec["gains"] = dict(parse_assignment(g) for g in args.gain)
        except ValueError as exc:
            raise GridError(str(exc)) from None
    for key, value in (("presets", args.preset), ("roads", args.road), ("seeds", args.seeds),
                       ("first_seed", args.first_seed), ("speeds", args.speed),
                       ("hardware", args.hardware), ("duration", args.duration)):
        if value is not None:
            spec[key] = value
    return spec


def plan(grid) -> dict:
    """point -> (cases, passive cases); ValueError from a case the engine refuses."""
    return {pt: (grid.cases(pt), grid.baseline(pt)) for pt in grid.points()}


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    out = Path(args.out)
    try:
        grid = make_grid(spec_of(args))
        jobs = plan(grid)
        out.mkdir(parents=True, exist_ok=True)
        store = RunStore(out / "runs.jsonl")
    except (GridError, ValueError, OSError) as exc:
        for line in str(exc).splitlines():
            print(f"cabrig_sweep: error: {line}", file=sys.stderr)
        return 2
    cases = [c for runs, base in jobs.values() for c in (*runs, *base)]
    print(f"cabrig_sweep: {len(jobs)} points x {len(grid.seeds)} seeds, "
          f"{len(store.runs)} runs already in {store.path}", file=sys.stderr)
    try:
        run_all(cases, store, args.workers, "sweep", not args.no_progress)
    except KeyboardInterrupt:
        print(f"cabrig_sweep: interrupted; {len(store.runs)} finished runs are kept in "
              f"{store.path}: the same command resumes", file=sys.stderr)
        return 130
    results = {pt: ([store.run(c) for c in runs], [store.run(c) for c in base])
               for pt, (runs, base) in jobs.items()}
    doc = sweep_table.write(out, grid, results)
    plots = sweep_plots.delta_av_plots(out, grid, doc["points"])
    plots.append(sweep_plots.pareto_plot(out, grid, doc["points"]))
    print(f"cabrig_sweep: {out / 'results.csv'}, {out / 'results.json'}; plots: "
          + ", ".join(p.name for p in plots), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
