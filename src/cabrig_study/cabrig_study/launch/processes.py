"""Node processes: started in process groups of their own, stopped by PID.

Each node gets a session (process group) of its own, so a Ctrl-C on the terminal reaches only
the launcher, which then stops the nodes in order; a node started through `ros2 run` is
stopped with its wrapper (signals go to the group). Only processes started here are signalled.
"""

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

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
        with open(self.log_path, "w") as log:
            self.popen = subprocess.Popen(cmd.argv(ros2), stdout=log, stderr=subprocess.STDOUT,
                                          stdin=subprocess.DEVNULL, env=env,
                                          start_new_session=True)
        self.pid = self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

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
        p.popen.wait()
