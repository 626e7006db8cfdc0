"""One graph run: start the nodes, follow the plant, hot standby, stop, verdict.

`run_graph(spec)` is what `scripts/rig.sh` does (see options.USAGE): it starts every node of
nodes.commands(spec) as its own process, watches them until the plant ends, stops the others
(the one holding the bag last, so it closes it) and returns the exit status: 0 run completed, 1 run
failed, 130 interrupted. A controller (not the fallback) that dies while the fallback's process
runs is an event (hot standby), any other dead node fails the run.
"""

import os
import sys
import threading
import time
from dataclasses import dataclass, field

from . import processes
from .nodes import bag_keeper, commands
from .options import RunSpec

POLL_S = 0.1          # s wall between looks at the processes
PROGRESS_S = 1.0      # s wall between progress lines
STOP_S = 10.0         # s wall the nodes (not the bag's keeper) get to stop after SIGINT
STOP_RECORDER_S = 30.0


class GraphError(RuntimeError):
    """A run cannot start (e.g. an executable is missing)."""


@dataclass
class Outcome:
    code: int                      # 0 completed, 1 failed, 130 interrupted
    failed: str = ""               # why it failed
    events: list[str] = field(default_factory=list)   # hot-standby events
    wall_s: float = 0.0


def _describe(spec: RunSpec) -> str:
    mode = "realtime" if spec.realtime else "lockstep"
    return (f"rig.sh: scenario {spec.scenario}, {spec.duration:g} s, controllers "
            f"{' '.join(spec.controllers)} (active: {spec.select}), hardware "
            f"{spec.hw_front}/{spec.hw_rear}, vehicle {spec.configuration}, {mode}, "
            f"bag {spec.bag}")


class _Watch:
    """The processes of one run and the bookkeeping of the watch loop."""

    def __init__(self, spec: RunSpec, procs: list[processes.NodeProcess], err):
        self.spec, self.procs, self.err = spec, procs, err
        self.by_label = {p.label: p for p in procs}
        self.plant = self.by_label["plant"]
        self.done: set[str] = set()     # ended without failing the run
        self.events: list[str] = []
        self.t0 = time.monotonic()

    def _is_standby(self, label: str) -> bool:
        fallback = self.by_label.get(self.spec.fallback)
        return (label != self.spec.fallback and label in self.spec.controllers
                and fallback is not None and fallback.alive())

    def check(self) -> str:
        """One look at every node but the plant: '' while the run may go on, else why not."""
        for p in self.procs:
            if p is self.plant or p.label in self.done or p.alive():
                continue
            if p.label == "controller_select":   # ends once its switches are confirmed
                if p.returncode == 0:
                    self.done.add(p.label)
                    continue
                return (f"controller_select exited with status {p.returncode} (a switch was "
                        "refused or not confirmed)")
            if self._is_standby(p.label):
                self.done.add(p.label)
                event = (f"controller {p.label} died (status {p.returncode}) at "
                         f"{time.monotonic() - self.t0:.3f} s wall after the start")
                self.events.append(event)
                print(f"rig.sh: {event}; the mux falls back to {self.spec.fallback}",
                      file=self.err, flush=True)
                continue
            return f"{p.label} exited before the run ended"
        return ""


def _print_progress(spec: RunSpec, progress, t0: float, out) -> None:
    rate = f" ({progress.x_real_time}x real time)" if progress.x_real_time else ""
    print(f"rig.sh: t = {progress.sim_t:.2f} / {spec.duration:g} s sim{rate}, "
          f"{time.monotonic() - t0:.0f} s wall", file=out, flush=True)


def run_graph(spec: RunSpec, env: dict | None = None, out=sys.stdout, err=sys.stderr,
              interrupt: threading.Event | None = None, progress=None) -> Outcome:
    """Run the graph of `spec`. `env`: the nodes' environment (default os.environ; the
    ROS_DOMAIN_ID there is the run's). `interrupt`: set it to stop the run (exit 130).
    `progress`: a progress.Progress on the run's domain to report to (made, and closed, here
    when None)."""
    env = dict(os.environ if env is None else env)
    interrupt = interrupt or threading.Event()
    cmds = commands(spec)
    ros2 = processes.use_ros2()
    missing = processes.missing_executables(cmds, ros2)
    if missing:
        raise GraphError(f"executable(s) {', '.join(missing)} not found (are the cabrig "
                         "packages installed? source scripts/env.sh)")
    log_dir = spec.bag.parent / f"{spec.bag.name}.logs"   # the recorder creates the bag dir
    log_dir.mkdir(parents=True, exist_ok=True)
    own_progress = progress is None
    if own_progress:
        from .progress import Progress

        progress = Progress(int(env.get("ROS_DOMAIN_ID", "0")))
    print(_describe(spec), file=out, flush=True)
    procs: list[processes.NodeProcess] = []
    outcome = Outcome(0)
    t0 = time.monotonic()
    try:
        if processes.forking(env, ros2):
            procs += processes.start_forked(cmds, log_dir, env)
        else:
            for c in cmds:
                procs.append(processes.NodeProcess(c, log_dir, env, ros2))
        watch = _Watch(spec, procs, err)
        last_progress = t0
        while watch.plant.alive():
            failed = watch.check()
            if not failed and time.monotonic() - t0 > spec.timeout:
                failed = f"timeout: the run took more than {spec.timeout:g} s (wall)"
            if failed or interrupt.is_set():
                outcome.failed = failed
                break
            if not spec.quiet and time.monotonic() - last_progress >= PROGRESS_S:
                _print_progress(spec, progress, t0, out)
                last_progress = time.monotonic()
            time.sleep(POLL_S)
        else:
            rc = watch.plant.returncode
            if rc != 0:
                outcome.failed = f"the plant exited with status {rc}"
        outcome.events = watch.events
    finally:
        if interrupt.is_set():
            print("\nrig.sh: interrupted; stopping the nodes", file=err, flush=True)
        keeper = [p for p in procs if p.label == bag_keeper(cmds)]
        processes.stop([p for p in procs if p not in keeper], STOP_S, err)
        processes.stop(keeper, STOP_RECORDER_S, err)
        if own_progress:
            progress.close()
        if spec.bag.is_dir():
            final = spec.bag / "logs"
            log_dir.rename(final)
            log_dir = final
            for p in procs:
                p.log_path = final / p.log_path.name
    outcome.wall_s = time.monotonic() - t0
    if interrupt.is_set():
        outcome.code = 130
        return outcome
    if not outcome.failed and keeper and keeper[0].returncode != 0:
        outcome.failed = f"the {keeper[0].label} exited with status {keeper[0].returncode}"
    if not outcome.failed and not (spec.bag / "metadata.yaml").is_file():
        outcome.failed = f"the recorder did not close the bag ({spec.bag}/metadata.yaml missing)"
    if outcome.failed:
        outcome.code = 1
        print(f"rig.sh: run FAILED: {outcome.failed}; node logs in {log_dir}/", file=err)
        if spec.bag.is_dir() and not (spec.bag / "metadata.yaml").is_file():
            print(f"rig.sh: the bag was not closed (its {bag_keeper(cmds)} process died): "
                  f"`comfort_eval repair {spec.bag}` recovers what it stored", file=err)
        for p in procs:
            print(f"---- {p.label}.log (last lines)", file=err)
            for line in p.tail():
                print(line, file=err)
        return outcome
    if outcome.events:
        (log_dir / "events.log").write_text("".join(e + "\n" for e in outcome.events))
        print("rig.sh: events during the run (hot standby held):", file=out)
        for e in outcome.events:
            print(f"  {e}", file=out)
    print(f"rig.sh: run completed in {outcome.wall_s:.0f} s wall: {spec.bag}", file=out,
          flush=True)
    return outcome
