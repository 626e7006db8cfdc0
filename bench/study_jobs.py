"""Does running two rig.sh runs at a time pay on this machine? Prints wall times per setting.

Runs the same small study (passive + skyhook_active_c20 on `less`, --duration S each) with
--jobs 1 and --jobs 2 into a temporary directory and prints the wall time of each, the
speed-up and the x-real-time of the recording. Run inside `unshare -n` as the tests do:
    unshare -n bash -c 'ip link set lo up && source scripts/env.sh && python bench/study_jobs.py'
"""

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STUDY = Path(sys.executable).parent / "cabrig_study"


def timed(jobs: int, duration: float, out: Path) -> float:
    t0 = time.monotonic()
    subprocess.run([str(STUDY), "--out", str(out), "--name", f"jobs{jobs}", "--roads", "less",
                    "--controllers", "skyhook_active_c20", "--duration", f"{duration:g}",
                    "--jobs", str(jobs), "--seeds", "1"], check=True, stdout=subprocess.DEVNULL)
    return time.monotonic() - t0


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=10.0, help="sim s per run (default 10)")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        walls = {jobs: timed(jobs, a.duration, Path(tmp)) for jobs in (1, 2)}
    sim = 2 * a.duration
    for jobs, wall in walls.items():
        print(f"jobs={jobs}: {wall:6.1f} s wall for 2 runs x {a.duration:g} s "
              f"({sim / wall:.2f}x real time, including start-up and evaluation)")
    print(f"speed-up of jobs=2 over jobs=1: {walls[1] / walls[2]:.2f}x")


if __name__ == "__main__":
    main()
