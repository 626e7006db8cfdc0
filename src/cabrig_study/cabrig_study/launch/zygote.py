"""Fork the nodes of one run from one interpreter that imported their common modules once
(issue 15 start-up).

`python -m cabrig_study.launch.zygote` reads a JSON request on stdin, {"nodes": [{"argv":
[executable, ...], "log": path, "rt_priority": N}, ...]} (N > 0: the child runs under
SCHED_FIFO N, `cabrig_common.rtsched`; refused: `error: ...` in its log, exit 2): it imports
what every node imports (`BASE`: numpy, scipy.linalg, rclpy, the message packages,
cabrig_common; about half of a node process's start-up CPU), then forks one child per node at
once. Each child, a real process and leader of a session of its own (as
`Popen(start_new_session=True)`), its stdout and stderr to its log, imports the rest of its
executable's console-script entry point in parallel with the others and runs its `main(argv)`
as the console script would. rclpy is initialised only in the children. A child's
/proc/<pid>/comm is its executable's name (15 characters at most), its command line the
zygote's: tools that find nodes by command line run with CABRIG_FORK=0. The zygote writes
`started <index> <pid>` for each child, then `exited <pid> <status>` as each ends (status as
Popen's returncode: -N for signal N) on stdout, and exits once all have.
"""

import importlib
import json
import os
import signal
import sys
import traceback
from importlib.metadata import entry_points

from cabrig_common.rtsched import set_fifo

BASE = ("numpy", "scipy.linalg", "yaml", "rclpy", "rclpy.executors", "rclpy.experimental",
        "rclpy.serialization", "sensor_msgs.msg", "std_msgs.msg", "rosgraph_msgs.msg",
        "diagnostic_msgs.msg", "rcl_interfaces.msg", "cabrig_common.node_runner",
        "cabrig_common.diagnostics", "cabrig_common.params", "cabrig_common.msgs",
        "cabrig_common.cdr", "cabrig_common.plausibility", "cabrig_common.vehicle")


def _child(entry, argv: list[str], log: str, rt_priority: int = 0) -> None:
    os.setsid()
    try:  # its name in ps, top and /proc/<pid>/comm: the executable's (its cmdline stays ours)
        with open("/proc/self/comm", "w") as f:
            f.write(os.path.basename(argv[0])[:15])
    except OSError:
        pass
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if rt_priority:
        try:
            set_fifo(rt_priority)
        except OSError as exc:
            print(f"error: SCHED_FIFO priority {rt_priority} refused: {exc}", flush=True)
            os._exit(2)
    os._exit(run_script(lambda: entry.load()(argv), argv))


def run_script(main, argv: list[str]) -> int:
    """Run a console script's `main()` in this (forked) process as the interpreter would run
    the script with `argv`: its exit status (an uncaught exception: a traceback, 1)."""
    sys.argv = argv
    code = 0
    try:
        main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:  # as the interpreter reports it for a console script
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    return code


def serve(request: dict, out) -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the launcher stops the children by PID
    scripts = {e.name: e for e in entry_points(group="console_scripts")}
    nodes = request["nodes"]
    missing = sorted({n["argv"][0] for n in nodes} - scripts.keys())
    if missing:
        print(f"error: no console script {', '.join(missing)}", file=sys.stderr)
        return 2
    for module in BASE:
        importlib.import_module(module)
    children = set()
    for i, n in enumerate(nodes):
        pid = os.fork()
        if pid == 0:
            _child(scripts[n["argv"][0]], n["argv"], n["log"], n.get("rt_priority", 0))
        children.add(pid)
        print(f"started {i} {pid}", file=out, flush=True)
    while children:
        pid, status = os.wait()
        children.discard(pid)
        code = os.waitstatus_to_exitcode(status)
        print(f"exited {pid} {code}", file=out, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(serve(json.load(sys.stdin), sys.stdout))
