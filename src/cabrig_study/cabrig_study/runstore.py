"""Finished offline runs, kept as they finish: one JSON line per run in an append-only file.

A run's key is a hash of its case (every field), so a restarted sweep or tuning skips what is
stored and a changed grid reuses the runs it shares with the old one. The runs are simulated in
chunks (the engine batches a chunk's cases); each line is written and flushed (fsync) as soon as
its chunk ends, so an interruption loses only the chunk still going. A last
line cut short by a crash is ignored (and overwritten by the next append). Several processes
may append to one file (O_APPEND, one write per line).
"""

import dataclasses
import hashlib
import json
import os
from pathlib import Path

from tqdm import tqdm

from .engine import simulate


def case_dict(case) -> dict:
    """The case's fields as plain JSON values (tuples as lists)."""
    return json.loads(json.dumps(dataclasses.asdict(case), default=str))


def run_key(case) -> str:
    """Stable key of a case: SHA-1 of its fields as canonical JSON."""
    text = json.dumps(case_dict(case), sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()


def metric(run: dict, name: str):
    """A metric of an evaluator run by dotted name (`end_stops.max_force_n`); None if absent."""
    value = run
    for part in name.split("."):
        if not isinstance(value, dict) or part not in value:
            return None
        value = value[part]
    return value


class RunStore:
    """The runs of one output directory (`runs.jsonl`): key -> {"case": ..., "run": ...}."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.runs: dict[str, dict] = {}
        self.torn = 0  # lines cut short by an interruption (ignored)
        self.reload()

    def reload(self) -> None:
        """Read what is stored (also what other processes appended since)."""
        if not self.path.exists():
            return
        with self.path.open("rb") as f:
            data = f.read()
        for line in data.split(b"\n"):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                self.runs[rec["key"]] = rec
            except (ValueError, KeyError):
                self.torn += 1

    def __contains__(self, key: str) -> bool:
        return key in self.runs

    def add(self, case, run: dict) -> None:
        key = run_key(case)
        rec = {"key": key, "case": case_dict(case), "run": run}
        line = json.dumps(rec, sort_keys=True) + "\n"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            if self._ends_torn():
                line = "\n" + line
            os.write(fd, line.encode())
            os.fsync(fd)
        finally:
            os.close(fd)
        self.runs[key] = rec

    def _ends_torn(self) -> bool:
        """True when the file does not end with a newline (a line cut short)."""
        size = self.path.stat().st_size if self.path.exists() else 0
        if size == 0:
            return False
        with self.path.open("rb") as f:
            f.seek(size - 1)
            return f.read(1) != b"\n"

    def run(self, case) -> dict:
        return self.runs[run_key(case)]["run"]


CHUNK = 4  # cases per engine call and worker: the engine batches them; an interrupt loses
#            at most the chunk in progress


def run_all(cases, store: RunStore, workers: int | None = None, desc: str = "runs",
            progress: bool = True) -> list[dict]:
    """The evaluator runs of `cases` (in order): those in `store` as stored, the rest simulated
    by the engine in chunks of CHUNK x workers cases (workers: cores, default all; 1: this
    thread alone; engine.simulate), each chunk stored as soon as it is done."""
    cases = list(cases)
    keys = dict.fromkeys(run_key(c) for c in cases)
    todo = list({run_key(c): c for c in cases if run_key(c) not in store}.values())
    chunk = CHUNK * (workers or os.cpu_count() or 1)
    with tqdm(total=len(keys), initial=len(keys) - len(todo), desc=desc, unit="run",
              disable=not progress, leave=False) as bar:
        for i in range(0, len(todo), chunk):
            part = todo[i:i + chunk]
            runs = simulate(part, workers=workers, progress=False)
            for case, run in zip(part, runs, strict=True):
                store.add(case, run)
            bar.update(len(part))
    return [store.run(c) for c in cases]
