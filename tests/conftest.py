"""Shared fixtures: a ROS environment of the test's own, node processes ended by PID."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("MPLBACKEND", "Agg")
REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
_DOMAIN_BASE = os.getpid() % 200  # per pytest run; each test adds its own offset
_domain_counter = iter(range(10_000))


@pytest.fixture
def ros_domain(monkeypatch):
    """A ROS_DOMAIN_ID of this test's own (set in os.environ, so child processes inherit it)."""
    domain = 1 + (_DOMAIN_BASE + next(_domain_counter)) % 200  # Fast DDS allows 0..232
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"])
    return domain


class NodeProcesses:
    """Starts cabrig executables as separate processes and ends exactly those, by PID."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.procs: list[tuple[str, subprocess.Popen]] = []

    def start(
        self,
        executable: str,
        *args: str,
        params: dict | None = None,
        name: str | None = None,
        params_file: str | Path | None = None,
    ) -> subprocess.Popen:
        cmd = [str(BIN / executable), *args]
        ros = []
        if name:
            ros += ["-r", f"__node:={name}"]
        for k, v in (params or {}).items():
            ros += ["-p", f"{k}:={_ros_value(v)}"]
        if params_file:
            ros += ["--params-file", str(params_file)]
        if ros:
            cmd += ["--ros-args", *ros]
        label = name or executable
        log = open(self.log_dir / f"{label}-{len(self.procs)}.log", "wb")
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        proc.log_path = Path(log.name)
        self.procs.append((label, proc))
        return proc

    @staticmethod
    def output(proc) -> str:
        return proc.log_path.read_text(errors="replace")

    @staticmethod
    def stop(proc, sig=signal.SIGINT, timeout: float = 10.0) -> int:
        """Signal one process we started and wait for it; escalate to SIGKILL after timeout."""
        if proc.poll() is None:
            proc.send_signal(sig)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        return proc.returncode

    def stop_all(self) -> None:
        for _, proc in reversed(self.procs):
            self.stop(proc)


def _ros_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


@pytest.fixture
def nodes(ros_domain, tmp_path):
    """Start node processes with `nodes.start(...)`; all of them are ended after the test."""
    procs = NodeProcesses(tmp_path)
    yield procs
    procs.stop_all()


def wait_for(predicate, timeout: float, step: float = 0.02) -> bool:
    """Poll `predicate()` until true or `timeout` (s) passes."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return predicate()
