"""Benchmark of the offline evaluation (comfort_eval.evaluate): speed and memory.

1. A 20 s bag at 400 Hz with the topics a rig run records (5 IMUs, damper applied/command, end
   stops, steering, road posts, suspension state, a controller switch): evaluation time.
2. A long bag (default 1 h, `--hours`): written with comfort_eval.synthetic (comfort_eval.bag's
   BagWriter), then evaluated in a child process: seconds, x real time and peak RSS (bounded
   memory).

    python bench/bench_eval.py [--hours 1.0] [--keep DIR]

Figures measured on a loaded shared machine are pessimistic.
"""

import argparse
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cabrig_common import names as N
from comfort_eval.synthetic import write_bag

FS = 400.0


def signals(seconds: float, seed: int = 1, all_topics: bool = True) -> dict:
    n = int(round(seconds * FS))
    rng = np.random.default_rng(seed)

    def noise(cols, scale):
        return (rng.normal(size=(n, cols)) * scale).astype(float)

    acc = noise(3, [0.3, 0.3, 0.6])
    acc[:, 2] += 9.81
    four = (n, 4)
    sig = {
        N.IMU_B_PILLAR: {"acc": acc},
        N.IMU_FLOOR_FRONT_RIGHT: {"acc": noise(3, 0.3)},
        N.IMU_CAB_COG: {"acc": noise(3, 0.2), "q": np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))},
        N.IMU_CHASSIS_COG: {"acc": noise(3, 0.2), "q": np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))},
        N.IMU_FRONT_AXLE: {"acc": noise(3, 0.2)},
        N.DAMPER_APPLIED: {"position": noise(4, 0.01), "velocity": noise(4, 0.1),
                           "effort": noise(4, 1000.0)},
        N.END_STOPS: {"effort": np.zeros(four)},
        N.STEERING: {"position": np.zeros((n, 1))},
    }
    if all_topics:
        sig[N.DAMPER_COMMAND] = {"effort": noise(4, 1000.0)}
        sig[N.ROAD_POSTS] = {"position": noise(4, 0.01), "velocity": noise(4, 0.1)}
        sig[N.STATE] = {"position": noise(8, 0.01), "velocity": noise(8, 0.1)}
    return sig


def evaluate_child(bag: Path) -> tuple[float, float, dict]:
    """Evaluate in a fresh process; (seconds, peak RSS MiB, av)."""
    code = (
        "import json, resource, sys, time\n"
        "t = time.perf_counter()\n"
        "from comfort_eval.evaluate import evaluate_bag\n"
        "r = evaluate_bag(sys.argv[1])\n"
        "dt = time.perf_counter() - t\n"
        "print(json.dumps({'s': dt, 'rss': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,"
        " 'av': r['av'], 'duration': r['duration_s']}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(bag)], check=True, capture_output=True,
                         text=True)
    import json

    d = json.loads(out.stdout.strip().splitlines()[-1])
    return d["s"], d["rss"] / 1024.0, d


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0, help="length of the long bag, h")
    ap.add_argument("--keep", type=Path, help="write the bags here and keep them")
    args = ap.parse_args()
    root = args.keep or Path(tempfile.mkdtemp(prefix="bench_eval_"))
    root.mkdir(parents=True, exist_ok=True)
    try:
        short = root / "short_20s"
        if not short.exists():
            write_bag(short, signals(20.0 + 1 / FS), FS,
                      switches=[(0.0, "passive"), (10.0, "lqr_q10")])
        from comfort_eval.evaluate import evaluate_bag

        evaluate_bag(short)  # warm the imports
        t = time.perf_counter()
        evaluate_bag(short)
        dt = time.perf_counter() - t
        print(f"20 s bag (11 topics, {sum(1 for _ in short.glob('*.mcap'))} file): evaluated in "
              f"{dt:.2f} s in process ({20.0 / dt:.0f}x real time)")
        s, rss, _ = evaluate_child(short)
        print(f"20 s bag, fresh process (imports included): {s:.2f} s, peak RSS {rss:.0f} MiB")

        seconds = args.hours * 3600.0
        long = root / f"long_{args.hours:g}h"
        if not long.exists():
            t = time.perf_counter()
            step = 60.0  # one minute of signals at a time: bounded memory for the writer too
            blocks = (signals(min(step, seconds - k * step), seed=k)
                      for k in range(int(np.ceil(seconds / step))))
            count = write_bag(long, blocks, FS, switches=[(0.0, "passive")],
                              progress=lambda s: print(f"  written {s:.0f} s of {seconds:.0f} s",
                                                       file=sys.stderr, flush=True))
            print(f"{args.hours:g} h bag: {count} messages written in "
                  f"{time.perf_counter() - t:.0f} s")
        size = sum(p.stat().st_size for p in long.iterdir()) / 2**20
        s, rss, d = evaluate_child(long)
        print(f"{args.hours:g} h bag ({size:.0f} MiB): evaluated in {s:.1f} s "
              f"({d['duration'] / s:.1f}x real time), peak RSS {rss:.0f} MiB, av {d['av']:.3f}")
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"benchmark process (writer) peak RSS {peak:.0f} MiB")
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
