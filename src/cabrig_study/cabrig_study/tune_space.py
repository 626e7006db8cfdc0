"""What a tuning searches and where it keeps its trials: gain ranges checked against the law's
validators, the seeds, the constraint cases, and the Optuna storage (an SQLite file by default,
any RDB URL, or a journal file).

Seeds: `N` (a count: training 1..N, validation the M after the training's last) or a list
`A-B` / `A,B,C`. A constraint case `SCENARIO[@S]:METRIC[,METRIC]` runs once per trial (and
once for passive) on that scenario for S s (default: the scenario's duration); each METRIC
(`av`, `end_stop`, `roll`: the evaluator's av, end_stops.max_force_n,
handling.cab_roll_max_rad) must be no higher than passive's on the same case: the constraint
value (m - m_passive) / max(m_passive, floor) <= 0.

Storage forms: `sqlite:///PATH` and every other SQLAlchemy URL (`postgresql://user:pw@host/db`,
`mysql+pymysql://...`; the driver must be installed) open an `optuna.storages.RDBStorage` with
heartbeats (a worker killed mid-trial has that trial failed and retried once by the next worker
that runs); `journal:PATH` or a PATH ending in `.log`/`.journal` opens a `JournalStorage` on a
`JournalFileBackend` (one append-only file; on a shared file system several machines can use
it). A storage that cannot be opened is a `StorageError` before any trial runs.
"""

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import optuna

from .grid import GridError, check_gains, parse_assignment

# heartbeats, metric names: stable in practice, labelled experimental by Optuna
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
HEARTBEAT_S = 60   # RDB storages: a trial whose worker sent no heartbeat for GRACE_S is failed
GRACE_S = 180


class StorageError(RuntimeError):
    """The Optuna storage cannot be opened."""


@dataclass(frozen=True)
class GainRange:
    name: str
    lo: float
    hi: float
    log: bool = False

    def suggest(self, trial) -> float:
        return trial.suggest_float(self.name, self.lo, self.hi, log=self.log)

    def as_dict(self) -> dict:
        return {"name": self.name, "lo": self.lo, "hi": self.hi, "log": self.log}


def parse_range(text: str) -> GainRange:
    """`NAME=LO:HI` or `NAME=LO:HI:log` -> GainRange; ValueError on anything else."""
    name, values = parse_assignment(text)
    parts = values.split(":")
    log = len(parts) == 3 and parts[2] == "log"
    try:
        if len(parts) not in (2, 3) or (len(parts) == 3 and not log):
            raise ValueError
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"gain range {text!r}: expected NAME=LO:HI or NAME=LO:HI:log") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"gain range {text!r}: need finite LO < HI")
    if log and lo <= 0:
        raise ValueError(f"gain range {text!r}: a log range needs LO > 0")
    return GainRange(name, lo, hi, log)


def check_space(preset: str, texts) -> tuple[GainRange, ...]:
    """The ranges of `texts` for `preset`: both ends of each pass the law's validator; GridError
    listing every problem (and for no ranges at all)."""
    problems, ranges = [], []
    for t in texts or ():
        try:
            ranges.append(parse_range(t))
        except ValueError as exc:
            problems.append(str(exc))
    if not ranges and not problems:
        problems.append("no --gain NAME=LO:HI to tune")
    names = [r.name for r in ranges]
    if len(set(names)) != len(names):
        problems.append(f"a gain is given twice: {names}")
    problems += check_gains(preset, [(r.name, v) for r in ranges for v in (r.lo, r.hi)])
    if problems:
        raise GridError("\n".join(dict.fromkeys(problems)))
    return tuple(ranges)


def seed_spec(text: str) -> int | tuple[int, ...]:
    """argparse type of --train-seeds / --val-seeds: `N` (a count >= 1) or `A-B` / `A,B,C`
    (seeds >= 0, none twice)."""
    import argparse

    text = str(text).strip()
    try:
        if "-" in text:
            a, b = (int(x) for x in text.split("-"))
            seeds = tuple(range(a, b + 1))
        elif "," in text:
            seeds = tuple(int(x) for x in text.split(","))
        else:
            n = int(text)
            if n < 1:
                raise ValueError
            return n
        if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds {text!r}: expected a count N >= 1, A-B (A <= B) "
                                         "or A,B,C (integers >= 0, none twice)") from None
    return seeds


def seeds_of(train, val) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The training and validation seeds of two seed_spec values (counts: training 1..N,
    validation the M after the training's last); GridError when they share a seed."""
    train = tuple(range(1, train + 1)) if isinstance(train, int) else tuple(train)
    val = (tuple(range(max(train) + 1, max(train) + val + 1)) if isinstance(val, int)
           else tuple(val))
    common = sorted(set(train) & set(val))
    if common:
        raise GridError(f"validation seeds {common} are training seeds too: held-out seeds must "
                        "not be trained on")
    return train, val


# constraint metrics: the evaluator record's name, the floor of the normalisation
CONSTRAINT_METRICS = {"av": ("av", 1e-3), "end_stop": ("end_stops.max_force_n", 1.0),
                      "roll": ("handling.cab_roll_max_rad", 1e-4)}


@dataclass(frozen=True)
class ConstraintCase:
    scenario: str
    metrics: tuple[str, ...]
    duration: float | None = None  # s; None: the scenario's default

    def as_dict(self) -> dict:
        return {"scenario": self.scenario, "metrics": list(self.metrics),
                "duration": self.duration}

    def values(self, run: dict, passive: dict) -> list[float]:
        """One constraint value per metric (<= 0: no higher than passive's)."""
        from .runstore import metric

        out = []
        for m in self.metrics:
            name, floor = CONSTRAINT_METRICS[m]
            mine, base = metric(run, name), metric(passive, name)
            out.append((mine - base) / max(abs(base), floor))
        return out


def parse_constraint(text: str) -> ConstraintCase:
    """`SCENARIO[@S]:METRIC[,METRIC]` -> ConstraintCase; GridError on an unknown scenario or
    metric or a bad duration."""
    from road_rig.scenarios import SCENARIOS

    head, sep, metrics = str(text).partition(":")
    scenario, at, seconds = head.partition("@")
    names = tuple(m.strip() for m in metrics.split(",") if m.strip())
    problems, duration = [], None
    if not sep or not names:
        problems.append(f"constraint {text!r}: expected SCENARIO[@S]:METRIC[,METRIC] with "
                        f"METRIC one of {', '.join(CONSTRAINT_METRICS)}")
    if at:
        try:
            duration = float(seconds)
            if not (math.isfinite(duration) and 0 < duration <= 3600):
                raise ValueError
        except ValueError:
            problems.append(f"constraint {text!r}: the duration after @ must be in (0, 3600] s")
    if scenario not in SCENARIOS:
        problems.append(f"constraint {text!r}: unknown scenario {scenario!r}; valid: "
                        + ", ".join(SCENARIOS))
    bad = [m for m in names if m not in CONSTRAINT_METRICS]
    if bad:
        problems.append(f"constraint {text!r}: unknown metric(s) {', '.join(bad)}; valid: "
                        + ", ".join(CONSTRAINT_METRICS))
    if problems:
        raise GridError("\n".join(problems))
    return ConstraintCase(scenario, names, duration)


def default_storage(out: Path) -> str:
    return f"sqlite:///{Path(out).resolve() / 'optuna.db'}"


def open_storage(text: str):
    """The Optuna storage that `text` names (see the module's docstring)."""
    journal = text.startswith("journal:") or text.endswith((".log", ".journal"))
    try:
        if journal:
            from optuna.storages.journal import JournalFileBackend

            path = text.removeprefix("journal:")
            return optuna.storages.JournalStorage(JournalFileBackend(path))
        if "://" not in text:
            raise ValueError("expected an RDB URL (sqlite:///FILE, postgresql://...) or a "
                             "journal file (journal:PATH, PATH.log)")
        return optuna.storages.RDBStorage(
            text, heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S,
            heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(
                max_retry=1))
    except Exception as exc:  # noqa: BLE001 - every driver's own error means "cannot open"
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, ImportError):
            first += " (the URL's database driver, e.g. psycopg2-binary for postgresql://)"
        raise StorageError(f"cannot open the Optuna storage {text!r}: {first}") from exc
