"""Benchmark of the truck model core (cab_plant): prints x-real-time figures.

1. One TruckModel, 20 s of a rough road, for each hardware kind: step() alone; step() +
   sensors() every step as plant_node calls them; run() (open loop, every sensor channel at
   every step; its outputs are computed on all cores).
2. TruckBatch of 256 variants, 20 s: with the cab damping swept (every variant has its own
   matrices) and with one plant for all (the variants differ in their commands, as in a sweep
   of controller gains): total simulated time of all variants / wall time (blocks of variants
   on all cores; NUMBA_NUM_THREADS=1 for the one-core figure).
The compiled kernels are loaded first (from numba's cache: once per process; that time is
printed on its own). Wall and CPU time are both printed: on a shared, loaded machine the CPU
figure is the fairer one for serial work. Single model: CPU of the thread that runs it
(time.thread_time; OpenBLAS's worker threads keep spinning for ~0.1 s after the constructor's
matrix exponentials, which process CPU would charge to the first steps). Batch: process CPU.
Targets: single >= 100x, batch >= 2,000x real time.
"""

import argparse
import time

import numba
import numpy as np
from scipy import signal

from cab_plant.batch import TruckBatch
from cab_plant.hardware import KINDS
from cab_plant.truck import RoadInput, TruckModel
from cab_plant.warmup import warm_up
from cabrig_common.vehicle import load_vehicle

DT = 0.0025


def road(n: int, seed: int = 1) -> np.ndarray:
    """(n + 1, 9) band-limited random post heights (~8 mm r.m.s.), velocities, no steering."""
    rng = np.random.default_rng(seed)
    sos = signal.butter(2, [0.5, 20.0], btype="bandpass", fs=1 / DT, output="sos")
    z = signal.sosfilt(sos, rng.normal(size=(n + 1, 4)), axis=0)
    z *= 0.008 / z.std()
    u = np.zeros((n + 1, 9))
    u[:, :4], u[:, 4:8] = z, np.gradient(z, DT, axis=0)
    return u


def timed(fn, cpu_clock=time.process_time):
    w0, c0 = time.perf_counter(), cpu_clock()
    fn()
    return time.perf_counter() - w0, cpu_clock() - c0


def bench_single(duration: float) -> None:
    n = int(round(duration / DT))
    u = road(n)
    roads = [RoadInput(r[:4], r[4:8], r[8]) for r in u]
    cmd = np.zeros(4)
    print(f"single TruckModel, {duration:g} s simulated ({n} steps):")
    for kind in KINDS:
        for with_sensors in (False, True):
            m = TruckModel(load_vehicle(), kind)

            def run(m=m, with_sensors=with_sensors):
                for k in range(n):
                    m.step(cmd, roads[k], roads[k + 1])
                    if with_sensors:
                        m.sensors()

            wall, cpu = timed(run, time.thread_time)
            what = "step + sensors" if with_sensors else "step"
            print(f"  {kind:18s} {what:15s} {duration / wall:7.0f}x real time (wall)"
                  f" {duration / cpu:7.0f}x (thread cpu) stop substeps {m._core.contact_substeps}")
        m = TruckModel(load_vehicle(), kind)
        cmds = np.zeros((n, 4))
        wall, cpu = timed(lambda m=m, cmds=cmds: m.run(cmds, u), time.thread_time)
        print(f"  {kind:18s} {'run (all out)':15s} {duration / wall:7.0f}x real time (wall)"
              f" {duration / cpu:7.0f}x (thread cpu)")


def bench_batch(duration: float, variants: int) -> None:
    n = int(round(duration / DT))
    u = road(n)
    vehicle = load_vehicle()
    rng = np.random.default_rng(0)
    setups = {
        "own matrices (cab.c_f swept)": (
            lambda: TruckBatch.variants(vehicle, {"cab.c_f": np.linspace(1500.0, 8000.0,
                                                                         variants)},
                                        hardware_front="passive"), np.zeros((variants, 4))),
        "one plant (commands differ)": (
            lambda: TruckBatch([vehicle] * variants, hardware_front="active_ideal"),
            rng.normal(0.0, 300.0, (variants, 4))),
    }
    for label, (make, cmd) in setups.items():
        t0 = time.perf_counter()
        batch = make()
        build = time.perf_counter() - t0

        def run(batch=batch, cmd=cmd, outputs=False):
            for k in range(n):
                batch.step(cmd, u[k], u[k + 1])
                if outputs:
                    batch.outputs()

        wall, cpu = timed(run)
        total = variants * duration
        print(f"batch of {variants} variants, {label}, {duration:g} s each (set-up {build:.1f} "
              f"s, {numba.get_num_threads()} kernel threads):")
        print(f"  step only          {total / wall:7.0f}x real time in total (wall)"
              f" {total / cpu:7.0f}x (cpu)")
        batch.reset()
        wall, cpu = timed(lambda batch=batch, cmd=cmd: run(batch, cmd, True))
        print(f"  step + outputs     {total / wall:7.0f}x real time in total (wall)"
              f" {total / cpu:7.0f}x (cpu)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run")
    ap.add_argument("--variants", type=int, default=256, help="batch size")
    args = ap.parse_args()
    t0 = time.perf_counter()
    warm_up()
    print(f"kernels loaded in {time.perf_counter() - t0:.2f} s (once per process)")
    bench_single(args.duration)
    bench_batch(args.duration, args.variants)


if __name__ == "__main__":
    main()
