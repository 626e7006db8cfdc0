"""What a tuning searches and where it keeps its trials: gain ranges checked against the law's
validators, and the Optuna storage (an SQLite file by default, any RDB URL, or a journal file).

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
