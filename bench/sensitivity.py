"""How much the headline comfort changes move with the least certain model parameters.

For each variant of the vehicle description or road (the frame's pitch centre, h_cg, the cab's
bushings and links, the cab stabiliser, the frame modes, the road level), the change of av
against passive on the same road and seed (mean and 95 % t-interval over the seeds) of the best
subcase of the thesis's active skyhook, semi-active skyhook and LQR, on the thesis's ideal
hardware, on the less and badly maintained roads. Offline (cabrig_study.offline), on both
cores; prints the markdown table of docs/study.md.
Usage: python bench/sensitivity.py [--seeds N] [--jobs N]
"""

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from cabrig_common.vehicle import load_vehicle
from cabrig_study.offline import at_least_one, run_case
from cabrig_study.plan import hardware
from comfort_eval.stats import mean_ci, pm
from road_rig.scenarios import ROAD_LEVEL, build

PRESETS = ("skyhook_active_c20", "skyhook_semi_c5", "lqr_q10")   # on the study's hardware
ROADS = ("less", "badly")
BUSHINGS = ("cab.k_x_front", "cab.k_y_front", "cab.k_y_rear")


def variants(v: dict) -> dict:
    """name -> (vehicle overrides, road level factor)."""
    scale = {k: v[k] for k in BUSHINGS}
    return {
        "baseline": ({}, 1.0),
        "pitch centre at the sprung CoG (1.16 m)": ({"chassis.h_pitch": v["chassis.h_cg"]},
                                                    1.0),
        "pitch centre 0.85 m": ({"chassis.h_pitch": 0.85}, 1.0),
        "h_cg 1.67 m (the driving case's)": ({"chassis.h_cg": 1.67, "chassis.h_s": 0.75}, 1.0),
        "h_cg 0.96 m": ({"chassis.h_cg": 0.96, "chassis.h_s": 0.04}, 1.0),
        "bushings and links x 0.5": ({k: 0.5 * x for k, x in scale.items()}, 1.0),
        "bushings and links x 2": ({k: 2.0 * x for k, x in scale.items()}, 1.0),
        "no cab stabiliser": ({"cab.k_arb": 0.0}, 1.0),
        "cab stabiliser x 2": ({"cab.k_arb": 2 * v["cab.k_arb"]}, 1.0),
        "rigid frame": ({"frame.f_bend": 100.0, "frame.f_tors": 100.0}, 1.0),
        "soft frame (6 / 4 Hz)": ({"frame.f_bend": 6.0, "frame.f_tors": 4.0}, 1.0),
        "road level x 0.5": ({}, 0.5),
        "road level x 2": ({}, 2.0),
    }


def _one(job):
    name, preset, road, seed, overrides, level = job
    v = {**load_vehicle(), **overrides}
    sc = build(road, seed=seed, gd0=ROAD_LEVEL[road] * level)
    return job[:4], run_case(preset, sc, hardware(preset), 20.0, v).av


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=at_least_one, default=4, help="road seeds per case (default 4)")
    ap.add_argument("--jobs", type=at_least_one, default=2, help="processes (default 2)")
    args = ap.parse_args()
    seeds = range(1, args.seeds + 1)
    table = variants(load_vehicle())
    jobs = [(name, p, road, s, ov, lv) for name, (ov, lv) in table.items()
            for p in ("passive", *PRESETS) for road in ROADS for s in seeds]
    t0 = time.monotonic()
    with ProcessPoolExecutor(args.jobs) as pool:
        av = dict(pool.map(_one, jobs))
    print(f"Δav against passive [%], mean ± 95 % interval over {args.seeds} seeds "
          f"({len(jobs)} runs, {time.monotonic() - t0:.0f} s)\n")
    cols = [f"{p} {road}" for road in ROADS for p in PRESETS]
    print("| variant | passive av less / badly [m/s²] | " + " | ".join(cols) + " |")
    print("|---|---|" + "---|" * len(cols))
    for name in table:
        passive = [np.mean([av[name, "passive", r, s] for s in seeds]) for r in ROADS]
        cells = []
        for road in ROADS:
            for p in PRESETS:
                change = [100 * (av[name, p, road, s] / av[name, "passive", road, s] - 1)
                          for s in seeds]
                iv = mean_ci(change)
                cells.append(pm(iv.mean, iv.half_width, "+.1f"))
        print(f"| {name} | {passive[0]:.3f} / {passive[1]:.3f} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
