"""Benchmark: the whole node graph as scripts/rig.sh starts it, everything recorded.

Runs `cabrig_study.launch.run_graph` (recorder, mux, controller, road rig, plant; lockstep) and
a probe on /clock in this process. Prints, per repeat: start-up (launch -> the first /clock,
i.e. step 0), stepping speed (sim s per wall s between the first and the last /clock), the
whole run's wall time, and whether the bag holds every step (nothing lost). Target (issue 15):
stepping >= 5x real time for a 60 s run, start-up < 3 s.

    source scripts/env.sh && ROS_DOMAIN_ID=91 python bench/bench_graph.py --duration 60
"""

import argparse
import json
import os
import tempfile
import threading
import time
from pathlib import Path

from tqdm import tqdm

from cabrig_common import names
from cabrig_common.names import DT, DT_NS
from cabrig_study.launch.options import parse
from cabrig_study.launch.progress import Progress
from cabrig_study.launch.run import run_graph
from comfort_eval.bag import BagReader


class ClockProbe(Progress):
    """Progress plus the wall times of the first and the last /clock message."""

    def __init__(self, domain_id: int):
        super().__init__(domain_id)
        from rosgraph_msgs.msg import Clock

        from cabrig_common import qos

        self.first = self.last = None
        self.node.create_subscription(Clock, names.CLOCK, self._on_clock, qos.STREAM)

    def _on_clock(self, _msg) -> None:
        now = time.monotonic()
        if self.first is None:
            self.first = now
        self.last = now


def one_run(args, bag: Path, domain: int) -> dict:
    spec = parse(["--scenario", args.scenario, "--controller", args.controller,
                  "--duration", f"{args.duration:g}", "--seed", "1", "--quiet", "--bag", str(bag)])
    probe = ClockProbe(domain)
    bar = tqdm(total=args.duration, unit="sim s", leave=False)
    done = threading.Event()

    def follow():
        while not done.wait(0.5):
            bar.n = round(probe.sim_t, 2)
            bar.refresh()

    threading.Thread(target=follow, daemon=True).start()
    t0 = time.monotonic()
    try:
        outcome = run_graph(spec, dict(os.environ, ROS_DOMAIN_ID=str(domain)),
                            out=open(os.devnull, "w"), progress=probe)
    finally:
        done.set()
        bar.close()
        probe.close()
    if outcome.code != 0:
        raise SystemExit(f"bench_graph: the run failed: {outcome.failed}")
    stamps = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
              for _, _, m in BagReader(bag).messages([names.STATE])}
    steps = round(args.duration / DT)   # states of steps 0 .. steps-1 (the last may follow)
    states = sum(1 for k in range(steps) if k * DT_NS in stamps)
    return {"startup_s": probe.first - t0, "stepping_x": args.duration / (probe.last - probe.first),
            "wall_s": outcome.wall_s, "x_overall": args.duration / outcome.wall_s,
            "states_recorded": states, "steps": steps, "lost": steps - states}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=60.0, help="sim s per run (default 60)")
    p.add_argument("--scenario", default="less")
    p.add_argument("--controller", default="skyhook_active_c20")
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--json", type=Path, help="also write the figures here")
    a = p.parse_args(argv)
    domain = int(os.environ.get("ROS_DOMAIN_ID", "91"))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.repeat):
            rows.append(one_run(a, Path(tmp) / f"run{i}", domain))
            r = rows[-1]
            print(f"run {i}: start-up {r['startup_s']:.2f} s, stepping {r['stepping_x']:.2f}x "
                  f"real time, whole run {r['wall_s']:.1f} s wall ({r['x_overall']:.2f}x), "
                  f"{r['states_recorded']}/{r['steps']} states recorded", flush=True)
    print(f"load average: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
