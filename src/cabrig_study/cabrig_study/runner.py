"""Runs a study's runs through scripts/rig.sh, a few at a time, showing progress.

Each concurrent run gets a ROS_DOMAIN_ID of its own (base + slot), so parallel node graphs never
see each other. A run that completed (rig.sh exited 0; its marker `logs/<run>.done` holds the
run's settings) is kept and not run again; any other bag of that name (an interrupted or failed
run, or one with other settings) is removed and run anew.
"""

import fcntl
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .plan import Run

_PROGRESS = re.compile(r"t =\s*([0-9.]+) /")


def repo_root() -> Path:
    """The cabrig checkout (CABRIG_ROOT from scripts/env.sh, else found from this file)."""
    if os.environ.get("CABRIG_ROOT"):
        return Path(os.environ["CABRIG_ROOT"])
    for parent in Path(__file__).resolve().parents:
        if (parent / "scripts" / "rig.sh").is_file():
            return parent
    raise RuntimeError("cannot find scripts/rig.sh; set CABRIG_ROOT to the cabrig checkout")


def _marker(log_dir: Path, run: Run) -> Path:
    return log_dir / f"{run.name}.done"


def _settings(run: Run) -> str:
    return json.dumps(asdict(run), sort_keys=True)


def recorded(log_dir: Path, run: Run) -> bool:
    """True when this run, with these settings, completed before (rig.sh exited 0)."""
    m = _marker(log_dir, run)
    return m.is_file() and m.read_text() == _settings(run)


@dataclass
class Job:
    run: Run
    bag: Path
    slot: int
    proc: subprocess.Popen | None = None
    sim_t: float = 0.0
    started: float = field(default_factory=time.monotonic)
    wall_s: float = 0.0


def _follow(job: Job, log_path: Path) -> None:
    """Copy rig.sh's output to its log, keeping the newest sim time it reported."""
    with open(log_path, "w") as log:
        for line in job.proc.stdout:
            log.write(line)
            m = _PROGRESS.search(line)
            if m:
                job.sim_t = float(m.group(1))


def _start(job: Job, rig: Path, log_dir: Path, domain: int) -> None:
    r = job.run
    cmd = [str(rig), "--scenario", r.scenario, "--controller", r.controller,
           "--duration", f"{r.duration_s:g}", "--seed", str(r.seed), "--hardware", r.hardware,
           "--bag", str(job.bag)]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    # SIGINT restored: rig.sh must be able to trap it (a shell cannot trap a signal ignored on
    # entry, as it is when the study itself was started in the background).
    job.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env=env, start_new_session=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    job.started = time.monotonic()
    threading.Thread(target=_follow, args=(job, log_dir / f"{r.name}.log"), daemon=True).start()


def _status(done: int, total: int, running: list[Job], t0: float) -> str:
    parts = [f"{j.run.name} t={j.sim_t:.1f}/{j.run.duration_s:g}s" for j in running]
    return f"[{done}/{total} runs, {time.monotonic() - t0:.0f} s] " + ", ".join(parts)


def run_all(runs: list[Run], study_dir: Path, jobs: int = 2, domain_base: int | None = None,
            rerun: bool = False, out=sys.stdout) -> dict[str, float]:
    """Run every run not yet recorded; returns {run name: wall seconds} of the runs made.
    Raises RuntimeError naming the failed runs (their logs are in study_dir/logs/)."""
    rig = repo_root() / "scripts" / "rig.sh"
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
    try:
        while todo or running:
            free = [s for s in range(jobs) if s not in {j.slot for j in running}]
            while todo and free:
                job = todo.pop(0)
                job.slot = free.pop(0)
                _start(job, rig, log_dir, (domain_base + job.slot) % 233)
                running.append(job)
            for job in [j for j in running if j.proc.poll() is not None]:
                running.remove(job)
                job.wall_s = time.monotonic() - job.started
                done += 1
                if job.proc.returncode == 0:
                    walls[job.run.name] = job.wall_s
                    _marker(log_dir, job.run).write_text(_settings(job.run))
                    print(f"study: done {job.run.name} ({job.wall_s:.1f} s wall)", file=out)
                else:
                    failed.append(job.run.name)
                    print(f"study: FAILED {job.run.name} (exit {job.proc.returncode}); "
                          f"log: {log_dir / (job.run.name + '.log')}", file=out)
            if time.monotonic() - last >= 5 and running:
                print("study: " + _status(done, total, running, t0), file=out, flush=True)
                last = time.monotonic()
            time.sleep(0.2)
    finally:
        for job in running:  # interrupted: rig.sh stops its own nodes on SIGINT
            if job.proc.poll() is None:
                job.proc.send_signal(signal.SIGINT)
        for job in running:
            try:
                job.proc.wait(60)
            except subprocess.TimeoutExpired:
                job.proc.kill()
    if failed:
        raise RuntimeError(f"{len(failed)} run(s) failed: {', '.join(failed)}")
    return walls
