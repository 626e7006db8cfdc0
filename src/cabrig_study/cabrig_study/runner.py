"""Runs a study's runs through the graph launcher, a few at a time, showing progress.

Each concurrent run gets a ROS_DOMAIN_ID of its own (base + slot), so parallel node graphs never
see each other; its progress comes from the plant's /diagnostics on that domain (launch.progress).
A run that completed (the launcher returned 0; its marker `logs/<run>.done` holds the run's
settings) is kept and not run again; any other bag of that name (an interrupted or failed run,
or one with other settings) is removed and run anew.
"""

import fcntl
import json
import os
import shutil
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .launch.options import parse
from .launch.progress import Progress
from .launch.run import run_graph
from .plan import Run


def _marker(log_dir: Path, run: Run) -> Path:
    return log_dir / f"{run.name}.done"


def _settings(run: Run) -> str:
    return json.dumps(asdict(run), sort_keys=True)


def recorded(log_dir: Path, run: Run) -> bool:
    """True when this run, with these settings, completed before (rig.sh exited 0)."""
    m = _marker(log_dir, run)
    return m.is_file() and m.read_text() == _settings(run)


def rig_argv(run: Run, bag: Path) -> list[str]:
    """The rig.sh options of one study run."""
    return ["--scenario", run.scenario, "--controller", run.controller,
            "--duration", f"{run.duration_s:g}", "--seed", str(run.seed),
            "--hardware", run.hardware, "--bag", str(bag), "--quiet"]


@dataclass
class Job:
    run: Run
    bag: Path
    slot: int
    progress: Progress | None = None
    thread: threading.Thread | None = None
    code: int | None = None
    started: float = field(default_factory=time.monotonic)
    wall_s: float = 0.0

    @property
    def sim_t(self) -> float:
        return self.progress.sim_t if self.progress else 0.0

    def start(self, log_dir: Path, domain: int, interrupt: threading.Event) -> None:
        spec = parse(rig_argv(self.run, self.bag))
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        self.progress = Progress(domain)
        self.started = time.monotonic()

        def work():
            with open(log_dir / f"{self.run.name}.log", "w") as log:
                try:
                    self.code = run_graph(spec, env, out=log, err=log, interrupt=interrupt,
                                          progress=self.progress).code
                except Exception as exc:  # a launcher error is this run's failure
                    print(f"rig.sh: error: {exc}", file=log)
                    self.code = 1
                finally:
                    self.progress.close()

        self.thread = threading.Thread(target=work, name=self.run.name)
        self.thread.start()

    def done(self) -> bool:
        return self.thread is not None and not self.thread.is_alive()


def _status(done: int, total: int, running: list[Job], t0: float) -> str:
    parts = [f"{j.run.name} t={j.sim_t:.1f}/{j.run.duration_s:g}s" for j in running]
    return f"[{done}/{total} runs, {time.monotonic() - t0:.0f} s] " + ", ".join(parts)


def run_all(runs: list[Run], study_dir: Path, jobs: int = 2, domain_base: int | None = None,
            rerun: bool = False, out=sys.stdout) -> dict[str, float]:
    """Run every run not yet recorded; returns {run name: wall seconds} of the runs made.
    Raises RuntimeError naming the failed runs (their logs are in study_dir/logs/)."""
    log_dir = study_dir / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    lock = open(study_dir / ".lock", "w")  # one study at a time per directory
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise RuntimeError(f"another study is running in {study_dir}") from None
    if domain_base is None:
        domain_base = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    todo = []
    for r in runs:
        bag = study_dir / r.name
        if recorded(log_dir, r) and not rerun:
            continue
        for stale in (bag, Path(f"{bag}.logs"), _marker(log_dir, r)):
            if stale.is_dir():
                shutil.rmtree(stale)
            elif stale.exists():
                stale.unlink()
        todo.append(Job(r, bag, -1))
    kept = len(runs) - len(todo)
    if kept:
        print(f"study: {kept} of {len(runs)} runs already recorded in {study_dir} (kept)", file=out)
    total, done, failed, walls = len(todo), 0, [], {}
    running: list[Job] = []
    t0 = last = time.monotonic()
    interrupt = threading.Event()
    try:
        while todo or running:
            free = [s for s in range(jobs) if s not in {j.slot for j in running}]
            while todo and free:
                job = todo.pop(0)
                job.slot = free.pop(0)
                job.start(log_dir, (domain_base + job.slot) % 233, interrupt)
                running.append(job)
            for job in [j for j in running if j.done()]:
                running.remove(job)
                job.wall_s = time.monotonic() - job.started
                done += 1
                if job.code == 0:
                    walls[job.run.name] = job.wall_s
                    _marker(log_dir, job.run).write_text(_settings(job.run))
                    print(f"study: done {job.run.name} ({job.wall_s:.1f} s wall)", file=out)
                else:
                    failed.append(job.run.name)
                    print(f"study: FAILED {job.run.name} (exit {job.code}); "
                          f"log: {log_dir / (job.run.name + '.log')}", file=out)
            if time.monotonic() - last >= 5 and running:
                print("study: " + _status(done, total, running, t0), file=out, flush=True)
                last = time.monotonic()
            time.sleep(0.2)
    finally:
        interrupt.set()  # interrupted: each launcher stops its own nodes
        for job in running:
            job.thread.join()
    if failed:
        raise RuntimeError(f"{len(failed)} run(s) failed: {', '.join(failed)}")
    return walls
