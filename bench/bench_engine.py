"""Offline twin speed: x real time of one closed-loop case (the graph's lockstep protocol in
process, with evaluation) and of a batch of variants (gains and road seeds) with evaluation,
on all cores. Prints the figures README and docs/study.md quote.

    python bench/bench_engine.py [--variants 256] [--duration 20] [--workers N]
"""

import argparse
import os
import time

import numpy as np

from cabrig_study.engine import Case, simulate


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--variants", type=int, default=256)
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--workers", type=int, default=os.cpu_count())
    a = p.parse_args()
    simulate([Case("less", "skyhook_semi_c5", duration=0.5)], progress=False)  # kernels loaded
    for preset, standby, what in (("skyhook_semi_c5", (), "compiled loop"),
                                  ("lqr_q10", (), "compiled loop"),
                                  ("lqr_q10", ("passive",), "with the mux and a hot standby")):
        t0 = time.monotonic()
        simulate([Case("less", preset, seed=1, duration=a.duration, controllers=standby)],
                 progress=False, workers=1)
        wall = time.monotonic() - t0
        print(f"one case ({preset}, {a.duration:g} s, {what}, evaluated): "
              f"{wall:.2f} s wall, {a.duration / wall:.1f}x real time")
    c_sky = np.geomspace(500.0, 20e3, a.variants)
    cases = [Case("less", "skyhook_semi_c5", seed=i % 8, duration=a.duration,
                  gains={"c_sky": float(c)}, name=f"v{i}") for i, c in enumerate(c_sky)]
    load0 = os.getloadavg()[0]
    t0, c0 = time.monotonic(), time.process_time()
    runs = simulate(cases, progress=False, workers=a.workers)
    wall, cpu = time.monotonic() - t0, time.process_time() - c0
    sim = a.variants * a.duration
    best = min(range(len(runs)), key=lambda i: runs[i]["av"])
    print(f"batch of {a.variants} skyhook_semi variants ({a.duration:g} s each, evaluated, "
          f"{a.workers} workers): {wall:.2f} s wall, {sim / wall:.0f}x real time in total; "
          f"CPU {cpu:.2f} s ({1e3 * cpu / a.variants:.1f} ms a variant, {sim / cpu:.0f}x real "
          f"time per CPU second); lowest av {runs[best]['av']:.4f} m/s^2 at c_sky "
          f"{c_sky[best]:.0f} N s/m")
    print(f"load average (1 min) before the batch {load0:.1f}, after {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
