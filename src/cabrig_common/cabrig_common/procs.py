"""Processes from /proc (Linux): a launcher's process tree, command lines, memory, identity,
the Fast DDS shared-memory files a process holds.

Used by the soak benchmark (RSS of every process of a run) and the fault-injection tests (the
victim of a SIGKILL, no process outliving its launcher). A process that ends while it is being
read is simply absent from the answer.
"""

import os
from pathlib import Path

SHM = Path("/dev/shm")


def descendants(pid: int) -> list[int]:
    """`pid` and every process below it (/proc/<pid>/task/*/children), parents first."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop(0)
        out.append(p)
        try:
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as f:
                    todo += [int(c) for c in f.read().split()]
        except OSError:
            continue
    return out


def cmdline(pid: int) -> list[str]:
    """The argument vector of `pid` ([] once it is gone or a zombie)."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return [a.decode(errors="replace") for a in f.read().split(b"\0") if a]
    except OSError:
        return []


def runs(argv: list[str], executable: str) -> bool:
    """True if `argv` runs `executable` (directly, or as the script of an interpreter)."""
    return any(Path(a).name == executable for a in argv[:2])


def node_name(argv: list[str]) -> str | None:
    """The node name a process was given with `-r __node:=NAME`, if any."""
    return next((a.split(":=", 1)[1] for a in argv if a.startswith("__node:=")), None)


def rss_kb(pid: int) -> int | None:
    """Resident set size of `pid` in kB (VmRSS), None once it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def identity(pid: int) -> tuple[int, int] | None:
    """(pid, start time in clock ticks since boot): names one process even after its PID is
    reused; None once it is gone or a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return None if fields[0] == "Z" else (pid, int(fields[19]))


def alive(ident: tuple[int, int]) -> bool:
    """True while the process `identity()` named still runs."""
    return identity(ident[0]) == ident


def shm_files_locked_by(pid: int | None = None) -> set[Path]:
    """The Fast DDS lock files in /dev/shm (`fastrtps_*_el`, `*_sl`) that `pid` holds, or any
    live process if None (/proc/locks): what a live participant keeps and a SIGKILL leaves
    behind. A port's files may be held by every participant that listens on it."""
    by_inode = {}
    for f in SHM.iterdir():
        try:
            by_inode[f.stat().st_ino] = f
        except OSError:
            continue
    held = set()
    for line in Path("/proc/locks").read_text().splitlines():
        cols = line.split()
        if len(cols) >= 6 and cols[1] == "FLOCK" and (pid is None or cols[4] == str(pid)):
            f = by_inode.get(int(cols[5].split(":")[2]))
            if f is not None and f.name.startswith("fastrtps_"):
                held.add(f)
    return held
