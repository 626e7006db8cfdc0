"""Soak benchmark (issue 14): one long run of the rig.sh graph, measured from its bag and a probe.

Starts `scripts/rig.sh` (realtime by default, for `--minutes` of wall time from the first
state, then stopped with SIGINT as Ctrl-C would: rig.sh exits 130 with the bag closed; or
lockstep for `--sim-hours` of sim time, to its end: exit 0, or stopped after `--max-minutes`
of wall time with the sim time reached reported; Ctrl-C or SIGTERM stops it early the same
way and still reports) with hot standby
(skyhook_active_c20 behind the mux, passive the fallback), and measures:

- state interval: differences of the recorded `/cab/suspension/state` stamps (the plant's
  clock at publication: wall time in realtime, k * 2.5 ms in lockstep), p50/p99/max; missed
  steps: gaps > 1.5 periods (their count and the steps they skip); in lockstep also the wall
  time between the probe's receipt of consecutive states (its p50/p99/max and x real time);
- the plant's own counters from its last /diagnostics in the bag: deadline misses (realtime: a
  400 Hz tick more than 2 periods after the last), fail-safe steps, stale commands, timeouts;
  the mux's fallbacks and timeouts;
- command latency: the wall time from a state's publication to the arrival, at a probe
  subscriber in this process (a subscriber like the plant, same transport), of the
  /cab/damper/command that the mux forwarded for that state (stamped like it). Realtime:
  arrival - the state's stamp (the plant's wall clock when it published it). Lockstep (sim-time
  stamps): arrival of the command - arrival of the state at the probe (the plant's state -> the
  controller -> the mux -> the probe, without the first hop). The probe's own executor delay
  is included: the figure is an upper bound of what the plant sees. Realtime also: the command
  latency the plant itself measured (the age of each valid command on arrival, from its last
  /diagnostics: p50/p99 to 10 us bins, the maximum exact);
- RSS of every process of the graph (rig.sh and its descendants, /proc/<pid>/status VmRSS)
  every `--rss-every` s, with its least-squares slope in kB/min after the first minute;
- the machine load (1-min load average) while it ran.

Prints the figures and writes them as JSON (`--json`). The machine is shared: read the load
beside every figure.

    source scripts/env.sh
    python bench/soak.py                                # realtime, 10 min
    python bench/soak.py --mode lockstep --sim-hours 1  # lockstep, 1 h of sim time
    python bench/soak.py --mode lockstep --max-minutes 30  # as far as 30 min of wall time get

Lockstep: the probe keeps up with a sample of the steps only (`command_latency.n`) when the
machine is loaded; the state figures come from the bag, which holds every step.
"""

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from array import array
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cabrig_common import dds, names, procs, rtsched
from cabrig_common.background import BackgroundNode
from cabrig_common.names import DT_NS
from cabrig_common.plausibility import HORIZON_S

REPO = Path(__file__).resolve().parents[1]
RIG = REPO / "scripts" / "rig.sh"
WARMUP_S = 60.0  # s wall: RSS samples before this are start-up, not growth
TRANSIENT = {"sleep"}  # rig.sh's poll interval: a new process every 0.2 s


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="Figures: see the module docstring (bench/soak.py).")
    ap.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime")
    ap.add_argument("--minutes", type=float, default=10.0,
                    help="realtime: wall minutes of the run (default 10)")
    ap.add_argument("--sim-hours", type=float, default=1.0,
                    help="lockstep: hours of sim time (default 1)")
    ap.add_argument("--max-minutes", type=float, default=1440.0,
                    help="lockstep: stop (SIGINT, exit 130) after this many wall minutes "
                    "from the first state and report the sim time reached (default 1440)")
    ap.add_argument("--scenario", default="less", help="road scenario (default less)")
    ap.add_argument("--controller", action="append",
                    help="controller preset, repeatable (default: skyhook_active_c20 and "
                    "passive, hot standby)")
    ap.add_argument("--bag", type=Path,
                    help="keep the bag here (default: a temporary directory, deleted)")
    ap.add_argument("--json", type=Path, help="write the figures here (default: "
                    "bags/soak/<mode>_<UTC time>.json)")
    ap.add_argument("--rss-every", type=float, default=5.0, help="s between RSS samples")
    ap.add_argument("--standalone-recorder", action="store_true",
                    help="lockstep: the recorder its own process (rig.sh "
                    "--standalone-recorder; realtime runs always have it)")
    ap.add_argument("--standalone-mux", action="store_true",
                    help="realtime: the mux its own process (rig.sh --standalone-mux) instead of "
                    "composed with the plant")
    ap.add_argument("--rt-priority", type=int, default=0,
                    help="realtime: rig.sh --rt-priority N (the loop's nodes under SCHED_FIFO "
                    "N) and the probe at the same priority, so that it measures the graph "
                    "rather than its own queueing (default 0: the normal scheduler)")
    ap.add_argument("--domain", type=int, default=150 + os.getpid() % 50,
                    help="ROS_DOMAIN_ID (default 150 + pid %% 50)")
    a = ap.parse_args(argv)
    for name in ("minutes", "sim_hours", "rss_every", "max_minutes"):
        v = getattr(a, name)
        if not 0 < v <= 24 * 60:
            ap.error(f"--{name.replace('_', '-')} must be in (0, 1440], got {v:g}")
    if not 0 <= a.domain <= 232:
        ap.error(f"--domain must be in [0, 232], got {a.domain}")
    if a.bag is not None and a.bag.exists():
        ap.error(f"--bag {a.bag} exists")
    if a.standalone_mux and a.mode != "realtime":
        ap.error("--standalone-mux is for realtime soaks (in lockstep the mux has its own "
                 "process anyway)")
    if a.rt_priority and (a.mode != "realtime" or (why := rtsched.refusal(a.rt_priority))):
        ap.error(f"--rt-priority {a.rt_priority}: "
                 + ("needs --mode realtime" if a.mode != "realtime" else why))
    a.controller = a.controller or ["skyhook_active_c20", "passive"]
    a.duration = a.minutes * 60 if a.mode == "realtime" else a.sim_hours * 3600
    # realtime: a plant that misses ticks takes longer than its duration in steps: the soak
    # stops it after a.duration of wall time; the plant's own end lies beyond
    a.plant_duration = a.duration * (4 if a.mode == "realtime" else 1)
    return a


# ---- the probe: a subscriber like the plant ----------------------------------------------------
class Probe(BackgroundNode):
    """Receipt times of states and forwarded commands (raw CDR, stamps read from the bytes)."""

    def __init__(self, realtime: bool):
        from sensor_msgs.msg import JointState

        from cabrig_common import qos
        from comfort_eval.recorder import leading_stamp_ns

        self.realtime = realtime
        self._stamp = leading_stamp_ns
        self.latency_ns = array("q")
        self.step_wall_ns = array("q")  # lockstep: wall time between consecutive states
        self.newest_ns = None  # newest state stamp
        self.first_ns = None
        self._pending = {}  # lockstep: state stamp -> receipt (ns)
        self._last_state = None  # (stamp, receipt)
        self._state_sub = None
        self._qos, self._type = qos.STREAM, JointState
        super().__init__("soak_probe")
        # lockstep: the state subscription comes with the first command (before it, the plant
        # counts its state subscribers to start: the probe must not stand in for a controller)
        self.node.create_subscription(JointState, names.DAMPER_COMMAND, self._on_command,
                                      qos.STREAM, raw=True)

    def _on_state(self, raw):
        now, stamp = time.time_ns(), self._stamp(raw)
        if self.first_ns is None:
            self.first_ns = stamp
        self.newest_ns = stamp
        if self._last_state is not None and stamp == self._last_state[0] + DT_NS:
            self.step_wall_ns.append(now - self._last_state[1])
        self._last_state = (stamp, now)
        if not self.realtime:
            self._pending[stamp] = now
            if len(self._pending) > 4000:  # states whose command never came
                for s in [s for s in self._pending if s < stamp - 2000 * DT_NS]:
                    del self._pending[s]

    def _on_command(self, raw):
        now, stamp = time.time_ns(), self._stamp(raw)
        if self._state_sub is None and not self.realtime:  # realtime: the stamp is the time
            self._state_sub = self.node.create_subscription(
                self._type, names.STATE, self._on_state, self._qos, raw=True)
        if self.realtime:
            self.latency_ns.append(now - stamp)
            self.newest_ns = stamp
            if self.first_ns is None:
                self.first_ns = stamp
        elif stamp in self._pending:
            self.latency_ns.append(now - self._pending.pop(stamp))


# ---- processes and their memory ----------------------------------------------------------------
def label(pid: int) -> str | None:
    """A process's name for the report: the node name it was given, or the executable."""
    argv = procs.cmdline(pid)
    if not argv:
        return None
    words = [Path(a).name for a in argv[:2]]
    return procs.node_name(argv) or (words[-1] if words[0].startswith(("python", "bash"))
                                     else words[0])


class Sampler(threading.Thread):
    """Every `period` s: the RSS of each process of the graph, and the load average."""

    def __init__(self, root: int, period: float):
        super().__init__(daemon=True)
        self.root, self.period = root, period
        self.t0 = time.monotonic()
        self.rss: dict[str, list[tuple[float, int]]] = {}
        self.load: list[float] = []
        self.stop = threading.Event()

    def run(self):
        while not self.stop.is_set():
            t = time.monotonic() - self.t0
            self.load.append(os.getloadavg()[0])
            seen = {}
            for pid in procs.descendants(self.root):
                name, kb = label(pid), procs.rss_kb(pid)
                if name and kb:
                    n = seen[name] = seen.get(name, 0) + 1
                    key = name if n == 1 else f"{name}#{n}"  # e.g. a ros2-run wrapper
                    self.rss.setdefault(key, []).append((t, kb))
            self.stop.wait(self.period)


def rss_figures(rss: dict, warmup_s: float) -> dict:
    """Per process: first, last and peak RSS (kB) and the slope (kB/min) after the warm-up."""
    out = {}
    for name, samples in sorted(rss.items()):
        if len(samples) < 3 or name in TRANSIENT:
            continue  # rig.sh's short-lived helpers (option checks, subshells, sleep)
        t, kb = np.array(samples, dtype=float).T
        late = t >= min(warmup_s, t[-1] / 2)
        slope = float(np.polyfit(t[late] / 60, kb[late], 1)[0]) if late.sum() >= 3 else None
        out[name] = {"first_kb": int(kb[0]), "last_kb": int(kb[-1]), "peak_kb": int(kb.max()),
                     "slope_kb_per_min": None if slope is None else round(slope, 1),
                     "samples": int(t.size)}
    return out


# ---- figures -------------------------------------------------------------------------------
def spread_ms(ns) -> dict:
    """p50, p99, max of a set of durations (ns) in ms; n."""
    x = np.asarray(ns, dtype=float) * 1e-6
    if x.size == 0:
        return {"n": 0}
    p50, p99 = np.percentile(x, [50, 99])
    return {"n": int(x.size), "p50_ms": round(float(p50), 3), "p99_ms": round(float(p99), 3),
            "max_ms": round(float(x.max()), 3)}


def bag_figures(bag: Path) -> dict:
    """State intervals and gaps from the recorded stamps; the last diagnostics of each node."""
    from comfort_eval.bag import BagReader

    reader = BagReader(bag)
    stamps = np.fromiter((t for _, t, _ in reader.messages([names.STATE], raw=True)),
                         dtype=np.int64)
    gaps = np.diff(stamps)
    long = gaps[gaps > 1.5 * DT_NS]
    last = {}
    for _, _, msg in reader.messages([names.DIAGNOSTICS]):
        for st in msg.status:
            last[st.name] = {kv.key: kv.value for kv in st.values}
    return {"states": int(stamps.size), "interval": spread_ms(gaps),
            "gaps_over_1.5_periods": int(long.size),
            "steps_in_gaps": int(np.round(long / DT_NS).sum() - long.size),
            "diagnostics": last}


def counter(diag: dict, node: str, key: str) -> int | None:
    v = diag.get(node, {}).get(key)
    return None if v is None else int(float(v))


def summarise(a, rc: int, wall_s: float, bagf: dict, probe: Probe, sampler: Sampler) -> dict:
    diag = bagf.pop("diagnostics")
    sim_s = (bagf["states"] - 1) * DT_NS * 1e-9 if a.mode == "lockstep" else None
    minutes = (wall_s if a.mode == "realtime" else sim_s) / 60
    plant = {k: counter(diag, "plant_node", k) for k in (
        "steps", "deadline_misses", "failsafe_steps", "failsafe_count", "stale_commands",
        "timeouts", "road_starvation", "rejected_commands", "recorder_waits")}
    per_min = {k: round(v / minutes, 2) for k, v in plant.items()
               if v is not None and k != "steps" and minutes > 0}
    load = np.array(sampler.load or [os.getloadavg()[0]])
    out = {
        "mode": a.mode, "scenario": a.scenario, "controllers": a.controller,
        "rig_exit_status": rc, "wall_s": round(wall_s, 1),
        "duration_requested_s": a.duration,
        "load_1min": {"mean": round(float(load.mean()), 2), "max": round(float(load.max()), 2),
                      "min": round(float(load.min()), 2)},
        "cores": os.cpu_count(), **bagf,
        "plant": plant, "plant_per_minute": per_min,
        "mux": {k: counter(diag, "damper_mux", k) for k in ("fallbacks", "timeouts",
                                                            "forwarded", "skipped_steps")},
        "command_latency": spread_ms(probe.latency_ns),
        "plant_command_latency": {k: diag.get("plant_node", {}).get(f"command_latency_{k}")
                                  for k in ("p50_ms", "p99_ms", "max_ms", "n")},
        "rss": rss_figures(sampler.rss, WARMUP_S),
    }
    if a.mode == "lockstep":
        out["sim_s"] = round(sim_s, 3)
        out["x_real_time"] = round(sim_s / wall_s, 3)
        out["step_wall"] = spread_ms(probe.step_wall_ns)
    return out


def print_figures(f: dict) -> None:
    iv, lat = f["interval"], f["command_latency"]
    lines = [f"soak {f['mode']}: rig.sh exit {f['rig_exit_status']}, {f['wall_s']} s wall, "
             f"{f['states']} states; load {f['load_1min']['mean']} "
             f"(max {f['load_1min']['max']}) on {f['cores']} cores"]
    if f["mode"] == "lockstep":
        sw = f["step_wall"]
        lines.append(f"  {f['sim_s']} s sim time, {f['x_real_time']}x real time; step wall "
                     f"p50 {sw.get('p50_ms')} p99 {sw.get('p99_ms')} max {sw.get('max_ms')} ms")
    lines += [
        f"  state interval p50 {iv.get('p50_ms')} p99 {iv.get('p99_ms')} max {iv.get('max_ms')} "
        f"ms; gaps > 1.5 periods: {f['gaps_over_1.5_periods']} ({f['steps_in_gaps']} steps)",
        f"  plant: {f['plant']}",
        f"  per minute: {f['plant_per_minute']}",
        f"  mux: {f['mux']}",
        f"  command latency at the probe p50 {lat.get('p50_ms')} p99 {lat.get('p99_ms')} max "
        f"{lat.get('max_ms')} ms (n {lat['n']})",
    ]
    if f["mode"] == "realtime":
        pl = f["plant_command_latency"]
        lines.append(f"  command latency at the plant p50 {pl['p50_ms']} p99 {pl['p99_ms']} max "
                     f"{pl['max_ms']} ms (n {pl['n']})")
    lines += [
        "  RSS [kB]: first / last / peak, slope after the first minute [kB/min]:"]
    for name, r in f["rss"].items():
        lines.append(f"    {name:28s} {r['first_kb']:8d} {r['last_kb']:8d} {r['peak_kb']:8d} "
                     f"{r['slope_kb_per_min']}")
    print("\n".join(lines), flush=True)


def expected_status(a) -> tuple[int, ...]:
    """rig.sh's exit status of a good soak: 130 when the soak stopped it (SIGINT)."""
    return (130,) if a.mode == "realtime" else (0, 130)


def rig_command(a, bag: Path) -> list[str]:
    cmd = [str(RIG), "--scenario", a.scenario, "--bag", str(bag), "--quiet",
           "--duration", f"{a.plant_duration:g}",
           "--timeout", f"{min(300 + 30 * a.duration, HORIZON_S):g}"]
    for c in a.controller:
        cmd += ["--controller", c]
    return (cmd + (["--realtime"] if a.mode == "realtime" else [])
            + (["--standalone-recorder"] if a.standalone_recorder else [])
            + (["--standalone-mux"] if a.standalone_mux else [])
            + (["--rt-priority", str(a.rt_priority)] if a.rt_priority else []))


def run(a) -> dict:
    # CABRIG_FORK=0: every node its own command line, by which `label` names it
    os.environ.update(ROS_DOMAIN_ID=str(a.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                      CABRIG_FORK="0")
    dds.apply_network_defaults()
    if a.rt_priority:  # before the probe's node: its DDS threads inherit the policy
        rtsched.set_fifo(a.rt_priority)
    tmp = None if a.bag else Path(tempfile.mkdtemp(prefix="soak_"))
    bag = a.bag or tmp / "bag"
    probe = Probe(a.mode == "realtime")
    log = open(Path(tempfile.gettempdir()) / f"soak_rig_{os.getpid()}.log", "w")
    rig = subprocess.Popen(rig_command(a, bag), stdout=log, stderr=subprocess.STDOUT,
                           start_new_session=True)
    sampler = Sampler(rig.pid, a.rss_every)
    sampler.start()
    t0 = time.monotonic()
    first = None  # wall time of the first state
    try:
        try:
            with tqdm(total=round(a.duration), unit="s", desc=f"soak {a.mode}") as bar:
                while rig.poll() is None:
                    time.sleep(1.0)
                    if probe.first_ns is None:
                        continue
                    first = first or time.monotonic()
                    done = min(round((probe.newest_ns - probe.first_ns) * 1e-9), bar.total)
                    bar.update(done - bar.n)
                    if (a.mode == "realtime" and done >= bar.total
                            or time.monotonic() - first > a.max_minutes * 60):
                        break
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: stop early, report what was measured
            print("soak: interrupted; stopping rig.sh, figures of the run so far follow",
                  file=sys.stderr, flush=True)
        if rig.poll() is None:
            os.killpg(rig.pid, signal.SIGINT)  # rig.sh stops its nodes, closes the bag
            rig.wait(120)
        rc = rig.returncode
    finally:
        if rig.poll() is None:  # interrupted: rig.sh stops its nodes on SIGINT
            os.killpg(rig.pid, signal.SIGINT)
            rig.wait(60)
        sampler.stop.set()
        sampler.join(5)
        probe.close()
        log.close()
    wall = time.monotonic() - t0
    if rc not in expected_status(a):
        print(Path(log.name).read_text()[-3000:], file=sys.stderr)
    try:
        if not Path(bag).exists():
            raise SystemExit(f"soak: error: rig.sh exit {rc} left no bag ({log.name})")
        figures = summarise(a, rc, wall, bag_figures(bag), probe, sampler)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    figures["finished_utc"] = datetime.now(UTC).isoformat(timespec="seconds")
    return figures


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    a = parse_args(argv)
    # SIGTERM, and SIGINT also when a shell started the soak in the background with it
    # ignored: stop early and report (run() stops rig.sh)
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, _interrupt)
    figures = run(a)
    print_figures(figures)
    path = a.json or REPO / "bags" / "soak" / f"{a.mode}_{datetime.now(UTC):%Y%m%d_%H%M%S}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(figures, indent=1))
    print(f"figures: {path}")
    return 0 if figures["rig_exit_status"] in expected_status(a) else 1


if __name__ == "__main__":
    sys.exit(main())
