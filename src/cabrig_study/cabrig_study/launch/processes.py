"""Node processes: started in process groups of their own, stopped by PID.

Each node gets a session (process group) of its own, so a Ctrl-C on the terminal reaches only
the launcher, which then stops the nodes in order; a node started through `ros2 run` is
stopped with its wrapper (signals go to the group). Only processes started here are signalled.

Without a ros2 CLI the nodes of a run are forked from one interpreter that imported them once
(`zygote`, `start_forked`; `CABRIG_FORK=0` starts each console script instead): the same
processes, a fraction of the start-up CPU.
"""

import functools
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from cabrig_common import rtsched

from .nodes import NodeCommand


def use_ros2() -> bool:
    """True where a ros2 CLI knows the cabrig packages (a colcon install), else the console
    scripts are used."""
    if shutil.which("ros2") is None:
        return False
    probe = subprocess.run(["ros2", "pkg", "prefix", "cab_plant"], capture_output=True)
    return probe.returncode == 0


def missing_executables(cmds: list[NodeCommand], ros2: bool) -> list[str]:
    """The executables that cannot be started (none where ros2 run is used)."""
    if ros2:
        return []
    return sorted({c.executable for c in cmds if shutil.which(c.executable) is None})


class NodeProcess:
    """One started node: its command, Popen and log file."""

    def __init__(self, cmd: NodeCommand, log_dir: Path, env: dict, ros2: bool):
        self.cmd = cmd
        self.label = cmd.label
        self.log_path = log_dir / f"{cmd.label}.log"
        fifo = functools.partial(rtsched.set_fifo, cmd.rt_priority) if cmd.rt_priority else None
        with open(self.log_path, "w") as log:
            self.popen = subprocess.Popen(cmd.argv(ros2), stdout=log, stderr=subprocess.STDOUT,
                                          stdin=subprocess.DEVNULL, env=env,
                                          start_new_session=True, preexec_fn=fifo)
        self.pid = self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def wait(self) -> None:
        self.popen.wait()

    def signal(self, sig: int) -> None:
        """To its process group (it leads one), else to the process itself."""
        try:
            os.killpg(self.pid, sig)
        except (ProcessLookupError, PermissionError):
            try:
                self.popen.send_signal(sig)
            except ProcessLookupError:
                pass

    def tail(self, n: int = 5) -> list[str]:
        try:
            return self.log_path.read_text(errors="replace").splitlines()[-n:]
        except OSError:
            return []


def stop(procs: list[NodeProcess], timeout: float, err) -> None:
    """SIGINT to all at once; SIGKILL to those left after `timeout` s; reaps them."""
    for p in procs:
        if p.alive():
            p.signal(signal.SIGINT)
    deadline = time.monotonic() + timeout
    while any(p.alive() for p in procs) and time.monotonic() < deadline:
        time.sleep(0.05)
    for p in procs:
        if p.alive():
            print(f"rig.sh: {p.label} did not stop within {timeout:g} s; killing it", file=err)
            p.signal(signal.SIGKILL)
    for p in procs:
        p.wait()


class ForkedNode(NodeProcess):
    """A node forked by the run's zygote: a grandchild, whose exit status the zygote reports."""

    def __init__(self, cmd: NodeCommand, log_path: Path, zygote: "Zygote"):
        self.cmd, self.label, self.log_path = cmd, cmd.label, log_path
        self._zygote = zygote
        self.pid = None

    def alive(self) -> bool:
        return self.returncode is None

    @property
    def returncode(self) -> int | None:
        return self._zygote.status(self.pid)

    def signal(self, sig: int) -> None:
        if self.alive():
            try:
                os.killpg(self.pid, sig)
            except (ProcessLookupError, PermissionError):
                pass

    def wait(self) -> None:
        self._zygote.wait(self.pid)


class Zygote:
    """The `zygote` process of one run and the exit statuses it reports."""

    def __init__(self, cmds: list[NodeCommand], log_dir: Path, env: dict):
        self.nodes = [ForkedNode(c, log_dir / f"{c.label}.log", self) for c in cmds]
        request = {"nodes": [{"argv": c.argv(False), "log": str(n.log_path),
                              "rt_priority": c.rt_priority}
                             for c, n in zip(cmds, self.nodes, strict=True)]}
        self._exited: dict[int, int] = {}
        self._cond = threading.Condition()
        self.popen = subprocess.Popen([sys.executable, "-m", "cabrig_study.launch.zygote"],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      env=env, text=True, start_new_session=True)
        self.popen.stdin.write(json.dumps(request))
        self.popen.stdin.close()
        for line in self.popen.stdout:   # one `started i pid` per node, all at once
            _, i, pid = line.split()
            self.nodes[int(i)].pid = int(pid)
            if all(n.pid for n in self.nodes):
                break
        else:
            self.popen.wait()
            raise RuntimeError(f"the zygote ended (status {self.popen.returncode}) before it "
                               "started every node")
        threading.Thread(target=self._follow, daemon=True).start()

    def _follow(self) -> None:
        for line in self.popen.stdout:
            _, pid, code = line.split()
            with self._cond:
                self._exited[int(pid)] = int(code)
                self._cond.notify_all()
        self.popen.wait()
        with self._cond:   # the zygote is gone: every child it had has ended
            for n in self.nodes:
                self._exited.setdefault(n.pid, -signal.SIGKILL)
            self._cond.notify_all()

    def status(self, pid: int) -> int | None:
        with self._cond:
            return self._exited.get(pid)

    def wait(self, pid: int) -> None:
        """Until node `pid` has ended; once every node has, until the zygote has too."""
        with self._cond:
            self._cond.wait_for(lambda: pid in self._exited)
            last = all(n.pid in self._exited for n in self.nodes)
        if last:
            self.popen.wait()


def start_forked(cmds: list[NodeCommand], log_dir: Path, env: dict) -> list[ForkedNode]:
    """Every node of `cmds` forked at once from a new zygote (the order of `cmds`)."""
    return Zygote(cmds, log_dir, env).nodes


def forking(env: dict, ros2: bool) -> bool:
    """Fork the nodes (console scripts only; not with CABRIG_FORK=0)?"""
    return not ros2 and env.get("CABRIG_FORK", "1") != "0"
