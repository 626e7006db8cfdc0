"""Benchmark: the whole node graph as scripts/rig.sh starts it, everything recorded.

Runs `cabrig_study.launch.run_graph` (mux hosting the controller, road rig, the plant with the
recorder composed into its process; lockstep; `--standalone-controllers`: the controller its own
process, `--standalone-recorder`: the recorder its own process). Prints, per repeat:
start-up (launch -> the plant's "running", i.e. state 0 published), stepping speed (sim s per
wall s from state 0 to the plant's "duration reached", both from the wall stamps of the plant's
log), the whole run's wall time, whether the bag holds every step (nothing lost), the start-up
timeline (each node's first log line) and each process's CPU (sampled from /proc while it runs;
% of one core over the stepping). Target (issue 15): stepping >= 5x real time for a 60 s run,
start-up < 3 s.

    source scripts/env.sh && ROS_DOMAIN_ID=91 python bench/bench_graph.py --duration 60
"""

import argparse
import json
import os
import re
import tempfile
import threading
import time
from pathlib import Path

from tqdm import tqdm

from cabrig_common import names, procs
from cabrig_common.names import DT, DT_NS
from cabrig_study.launch.options import parse
from cabrig_study.launch.progress import Progress
from cabrig_study.launch.run import run_graph
from comfort_eval.bag import BagReader

LOG_LINE = re.compile(r"^\[\w+\] \[(\d+\.\d+)\] \[[^]]*\]: (.*)$")
TICK = os.sysconf("SC_CLK_TCK")


class CpuSampler:
    """CPU seconds (user + system) of every process below this one, by label, sampled every
    0.2 s (the last sample of a process counts: it may end between two)."""

    def __init__(self):
        self.cpu: dict[int, tuple[str, float]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.2):
            for pid in procs.descendants(os.getpid())[1:]:
                try:
                    with open(f"/proc/{pid}/stat") as f:
                        fields = f.read().rsplit(")", 1)[1].split()
                except OSError:
                    continue
                label = _comm(pid)  # each time: a forked node renames itself after its fork
                if label == "?" and pid in self.cpu:
                    label = self.cpu[pid][0]
                self.cpu[pid] = (label, (int(fields[11]) + int(fields[12])) / TICK)

    def stop(self) -> dict[str, float]:
        self._stop.set()
        self._thread.join()
        out: dict[str, float] = {}
        for label, s in self.cpu.values():
            out[label] = out.get(label, 0.0) + s
        return out


def _comm(pid: int) -> str:
    """The process's name (a console script's, also for a node forked by the zygote)."""
    try:
        with open(f"/proc/{pid}/comm") as f:
            return f.read().strip()
    except OSError:
        return "?"


def log_times(log_dir: Path) -> dict[str, list[tuple[float, str]]]:
    """{node log: [(wall time, message)]} of a run's node logs."""
    out = {}
    for log in sorted(log_dir.glob("*.log")):
        out[log.stem] = [(float(m[1]), m[2]) for m in map(LOG_LINE.match,
                                                           log.read_text().splitlines()) if m]
    return out


def one_run(args, bag: Path, domain: int) -> dict:
    argv = ["--scenario", args.scenario, "--controller", args.controller,
            "--duration", f"{args.duration:g}", "--seed", "1", "--quiet", "--bag", str(bag)]
    spec = parse(argv + (["--standalone-controllers"] if args.standalone_controllers else [])
                 + (["--standalone-recorder"] if args.standalone_recorder else []))
    progress = Progress(domain)
    bar = tqdm(total=args.duration, unit="sim s", leave=False)
    done = threading.Event()

    def follow():
        while not done.wait(0.5):
            bar.n = round(progress.sim_t, 2)
            bar.refresh()

    threading.Thread(target=follow, daemon=True).start()
    sampler = CpuSampler()
    t0 = time.time()
    try:
        outcome = run_graph(spec, dict(os.environ, ROS_DOMAIN_ID=str(domain)),
                            out=open(os.devnull, "w"), progress=progress)
    finally:
        cpu = sampler.stop()
        done.set()
        bar.close()
        progress.close()
    if outcome.code != 0:
        raise SystemExit(f"bench_graph: the run failed: {outcome.failed}")
    logs = log_times(bag / "logs")
    plant = dict((msg.split(";")[0].split(" after")[0], t) for t, msg in logs["plant"])
    first, last = plant["inputs present"], plant["duration reached"]
    stamps = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
              for _, _, m in BagReader(bag).messages([names.STATE])}
    steps = round(args.duration / DT)   # states of steps 0 .. steps-1 (the last may follow)
    states = sum(1 for k in range(steps) if k * DT_NS in stamps)
    plant_diag = {}   # the plant's last /diagnostics values (recorder_waits among them)
    for _, _, m in BagReader(bag).messages([names.DIAGNOSTICS]):
        for st in m.status:
            if st.name.startswith("plant_node"):
                plant_diag = {v.key: v.value for v in st.values}
    return {"startup_s": first - t0, "stepping_x": args.duration / (last - first),
            "wall_s": outcome.wall_s, "x_overall": args.duration / outcome.wall_s,
            "states_recorded": states, "steps": steps, "lost": steps - states,
            "first_log_s": {n: round(lines[0][0] - t0, 2) for n, lines in logs.items() if lines},
            "cpu_s": {k: round(v, 2) for k, v in sorted(cpu.items())},
            "cpu_pct_of_stepping": {k: round(100 * v / (last - first)) for k, v in
                                    sorted(cpu.items())},
            "cpu_ms_per_step": {k: round(1e3 * v / steps, 3) for k, v in sorted(cpu.items())},
            "cpu_ms_per_step_all": round(1e3 * sum(cpu.values()) / steps, 3),
            "recorder_waits": int(plant_diag.get("recorder_waits", 0)),
            "load": os.getloadavg()[0]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=60.0, help="sim s per run (default 60)")
    p.add_argument("--scenario", default="less")
    p.add_argument("--controller", default="skyhook_active_c20")
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--standalone-controllers", action="store_true",
                   help="the controller its own process (rig.sh --standalone-controllers)")
    p.add_argument("--standalone-recorder", action="store_true",
                   help="the recorder its own process (rig.sh --standalone-recorder)")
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
            print(f"  first log line (s after launch): {r['first_log_s']}")
            print(f"  CPU s per process (whole run): {r['cpu_s']}")
            print(f"  CPU ms per step (whole run / steps): {r['cpu_ms_per_step']}, in all "
                  f"{r['cpu_ms_per_step_all']}; the plant waited for the recorder "
                  f"{r['recorder_waits']} times")
    print(f"load average: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
