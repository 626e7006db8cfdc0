"""Shared fixtures: a ROS environment of the test's own, node processes ended by PID.

Marker `graph`: every test that starts node processes or a ROS node in the test process carries
it, so `./test.sh -m "not graph"` runs the unit tests alone. Tests using the `nodes` or
`ros_domain` fixture get it automatically; others mark themselves (`@pytest.mark.graph`). The
autouse guard `_graph_guard` makes an unmarked test that does start one fail (see there).
"""

import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from functools import cache
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from cabrig_common.dds import apply_network_defaults, clean_shm

# The network default of every script (loopback profile; cabrig_common.dds), for this process
# (the tests' own TestNodes) and every node process it starts.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
apply_network_defaults()
os.environ.setdefault("MPLBACKEND", "Agg")
REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
_DOMAIN_BASE = os.getpid() % 200  # per pytest run; each test adds its own offset
_domain_counter = iter(range(10_000))


pytest_plugins = ["pytester"]  # tests/test_graph_marker.py
GRAPH_FIXTURES = {"nodes", "ros_domain"}
# What an unmarked test's child processes get instead of a domain: rcl refuses it in
# rclpy.init ("ROS_DOMAIN_ID is not an integral number"), so no node can start there.
NO_GRAPH_DOMAIN = "unmarked_test_mark_it_graph"


def pytest_sessionstart(session):
    """Remove shared-memory segments that killed runs left (only those no live process holds)."""
    print(clean_shm(), file=sys.stderr)
    os.environ["CABRIG_SHM_CLEANED"] = "1"  # rig.sh runs of the tests skip it (scripts/env.sh)


@pytest.hookimpl(tryfirst=True)  # before `-m` deselects by marker
def pytest_collection_modifyitems(items):
    for item in items:
        if GRAPH_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.graph)


@cache
def _node_executables() -> frozenset[str]:
    """Console scripts of the cabrig packages that start a ROS node (made by node_runner.main_for
    or a package's own `_main_for` around node_runner.run)."""
    packages = {p.name for p in (REPO / "src").iterdir() if (p / "package.xml").exists()}
    names = set()
    for e in entry_points(group="console_scripts"):
        if e.module.split(".")[0] in packages:
            main = e.load()
            if "main_for" in getattr(main, "__qualname__", "") or \
                    getattr(main, "__module__", "") == "cabrig_common.node_runner":
                names.add(e.name)
    return frozenset(names)


_LOADING = []  # set while _node_executables imports the packages (an import may start a process)


def _is_node_executable(exe: str) -> bool:
    if _LOADING:
        return False
    _LOADING.append(exe)
    try:
        return exe in _node_executables()
    finally:
        _LOADING.clear()


def _not_marked(what: str):
    pytest.fail(f"this test {what} but is not marked `graph` (use the `nodes`/`ros_domain` "
                "fixture or @pytest.mark.graph; tests/conftest.py)", pytrace=False)


class _UnmarkedPopen(subprocess.Popen):
    """Popen for tests without the marker: no node executable, no ROS domain for children."""

    def __init__(self, args, *rest, env=None, **kw):
        argv = [args] if isinstance(args, str | os.PathLike) else list(args)
        exe = Path(str(argv[0])).name if argv else ""
        if _is_node_executable(exe) and not {"-h", "--help"} & {str(a) for a in argv[1:]}:
            _not_marked(f"starts the node executable {exe}")
        env = dict(os.environ if env is None else env, ROS_DOMAIN_ID=NO_GRAPH_DOMAIN)
        super().__init__(args, *rest, env=env, **kw)


@pytest.fixture(autouse=True)
def _graph_guard(request, monkeypatch):
    """A test without the `graph` marker may not start a ROS node: rclpy.init in the test
    process fails it at once, so does starting a node executable (but `--help`); any other child
    (rig.sh, a script) gets an invalid ROS_DOMAIN_ID, so a node it starts exits at rclpy.init."""
    if request.node.get_closest_marker("graph") is None:
        import rclpy

        def refuse_init(*args, **kwargs):
            _not_marked("starts a ROS node in the test process (rclpy.init)")

        monkeypatch.setattr(rclpy, "init", refuse_init)
        monkeypatch.setattr(subprocess, "Popen", _UnmarkedPopen)
    yield


class DomainClaim:
    """A ROS_DOMAIN_ID (1 ... 200) that no other test holds on this machine, this session's or
    another's (the machine is shared: two graphs in one domain see each other's topics, e.g. a
    recorder stored another test's states). Held by an exclusive lock on
    <tmp>/cabrig_ros_domain_<d>.lock (not inherited by child processes) until `release()`."""

    def __init__(self):
        for _ in range(200):
            domain = 1 + (_DOMAIN_BASE + next(_domain_counter)) % 200  # Fast DDS: 0 ... 232
            lock = open(Path(tempfile.gettempdir()) / f"cabrig_ros_domain_{domain}.lock", "w")
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                lock.close()
                continue
            self.domain, self._lock = domain, lock
            return
        raise RuntimeError("every ROS domain 1 ... 200 is held by another test")

    def release(self) -> None:
        self._lock.close()


@pytest.fixture
def ros_domain(monkeypatch):
    """A ROS_DOMAIN_ID of this test's own (set in os.environ, so child processes inherit it)."""
    claim = DomainClaim()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(claim.domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"])
    yield claim.domain
    claim.release()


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
        env: dict[str, str | None] | None = None,
    ) -> subprocess.Popen:
        """Start `executable`; `env` changes its environment (a value None removes a variable)."""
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
        environ = dict(os.environ)
        for k, v in (env or {}).items():
            if v is None:
                environ.pop(k, None)
            else:
                environ[k] = v
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                env=environ)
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


@contextmanager
def reaped(proc: subprocess.Popen):
    """`proc` (a process the test started) killed and reaped if it still runs at the end."""
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(30)


def wait_for(predicate, timeout: float, step: float = 0.02) -> bool:
    """Poll `predicate()` until true or `timeout` (s) passes."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return predicate()
