"""Calibrates the level Gd(n0) of the thesis's less and badly maintained roads and checks it.

Fitted: the maximum actuator force of active individual skyhook on the thesis's ideal actuator
(Ekberg & Hansson 2015, Table 5.2: c_sky = 10, 20, 50, 100 kNs/m, 20 s at 70 km/h), mean over
the seeds: Gd(n0) of each road is solved for (regula falsi in log Gd) so that the geometric
mean of the thesis/cabrig force ratios of the four subcases is 1.
Predicted, untouched by the fit: the maximum forces of every other thesis subcase (Tables 5.4,
5.6, 5.8, 5.10) and the comfort changes of all of them against passive (Tables 5.1, 5.3, 5.5,
5.7, 5.9), each a mean over the seeds with its 95 % interval.

Runs the truck model offline (cabrig_study.offline: the lockstep protocol in process),
on both cores. Prints markdown tables (docs/road_rig.md). Rerun after the truck model or the
vehicle description change, and set road_rig.scenarios.ROAD_LEVEL to the fitted values.
Usage: python bench/road_rig_calibration.py [--seeds N] [--iterations N] [--jobs N]
"""

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from cabrig_study.offline import at_least_one, run_case
from cabrig_study.plan import hardware
from cabrig_study.thesis import THESIS
from comfort_eval.stats import mean_ci, pm
from road_rig.scenarios import ROAD_LEVEL, build

FITTED = ("skyhook_active_c10", "skyhook_active_c20", "skyhook_active_c50",
          "skyhook_active_c100")
ROADS = ("less", "badly")


def _one(job):
    preset, road, seed, gd0, duration = job
    r = run_case(preset, build(road, seed=seed, gd0=gd0), hardware(preset), duration)
    return job, r


def run_all(jobs, pool):
    return {job[:3]: r for job, r in pool.map(_one, jobs)}


def mean_pm(x) -> str:
    iv = mean_ci(x)
    return pm(iv.mean, iv.half_width, ".2f")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=at_least_one, default=4, help="road seeds per case (default 4)")
    ap.add_argument("--iterations", type=at_least_one, default=6, help="fit iterations (default 6)")
    ap.add_argument("--duration", type=float, default=20.0, help="s per run (default 20)")
    ap.add_argument("--jobs", type=at_least_one, default=2, help="processes (default 2)")
    args = ap.parse_args()
    seeds = range(1, args.seeds + 1)
    gd = dict(ROAD_LEVEL)
    t0 = time.monotonic()
    with ProcessPoolExecutor(args.jobs) as pool:
        # log(thesis / cabrig force), geometric mean over the fitted subcases, falls with the
        # level (faster once the cab meets its stops): bracket its zero, then regula falsi in
        # log Gd (Illinois), per road
        lo = {road: (np.log(gd[road] / 16), None) for road in ROADS}
        hi = {road: (np.log(gd[road] * 16), None) for road in ROADS}

        def misfit(levels):
            res = run_all([(p, road, s, float(np.exp(levels[road])), args.duration)
                           for p in FITTED for road in ROADS for s in seeds], pool)
            return {road: float(np.mean([np.log(THESIS[p].max_force_kn[road] * 1e3 / np.mean(
                [res[p, road, s].max_force_n for s in seeds])) for p in FITTED]))
                for road in ROADS}

        f_lo, f_hi = misfit({r: lo[r][0] for r in ROADS}), misfit({r: hi[r][0] for r in ROADS})
        lo = {r: (lo[r][0], f_lo[r]) for r in ROADS}
        hi = {r: (hi[r][0], f_hi[r]) for r in ROADS}
        for road in ROADS:
            if not (lo[road][1] > 0 > hi[road][1]):
                raise SystemExit(f"{road}: the fit is not bracketed by Gd(n0) x 1/16 ... 16")
        side = dict.fromkeys(ROADS, 0)
        for it in range(args.iterations):
            x = {r: lo[r][0] - lo[r][1] * (hi[r][0] - lo[r][0]) / (hi[r][1] - lo[r][1])
                 for r in ROADS}
            fx = misfit(x)
            for r in ROADS:
                if fx[r] > 0:
                    lo[r] = (x[r], fx[r])
                    if side[r] == 1:
                        hi[r] = (hi[r][0], hi[r][1] / 2)
                    side[r] = 1
                else:
                    hi[r] = (x[r], fx[r])
                    if side[r] == -1:
                        lo[r] = (lo[r][0], lo[r][1] / 2)
                    side[r] = -1
                gd[r] = float(np.exp(x[r]))
            print(f"iteration {it + 1}: Gd(n0) less {gd['less']:.3g}, badly {gd['badly']:.3g} "
                  f"m^3, log misfit less {fx['less']:+.3f}, badly {fx['badly']:+.3f} "
                  f"({time.monotonic() - t0:.0f} s)", flush=True)
        presets = ["passive", *THESIS]
        res = run_all([(p, road, s, gd[road], args.duration) for p in presets
                       for road in ROADS for s in seeds], pool)
    print(f"\nfitted Gd(n0): less {gd['less']:.3g} m^3, badly {gd['badly']:.3g} m^3 "
          f"({args.seeds} seeds x {args.duration:g} s, {time.monotonic() - t0:.0f} s)\n")
    print("| preset | table | max force less [kN] | thesis | max force badly [kN] | thesis "
          "| Δav less [%] | thesis | Δav badly [%] | thesis | |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for p in THESIS:
        row = THESIS[p]
        cells = []
        for road in ROADS:
            cells += [mean_pm([res[p, road, s].max_force_n / 1e3 for s in seeds]),
                      f"{row.max_force_kn[road]:g}"]
        for road in ROADS:
            change = [100 * (res[p, road, s].av / res["passive", road, s].av - 1) for s in seeds]
            cells += [mean_pm(change), f"{row.change_pct[road]:+g}"]
        kind = "fitted" if p in FITTED else "predicted"
        print(f"| {p} | {row.force_table}, {row.comfort_table} | " + " | ".join(cells)
              + f" | {kind} (force) |")
    for road in ROADS:
        print(f"\npassive av {road}: "
              + mean_pm([res["passive", road, s].av for s in seeds]) + " m/s^2")


if __name__ == "__main__":
    main()
