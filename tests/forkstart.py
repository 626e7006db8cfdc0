"""Start many short-lived cabrig executables cheaply: `python tests/forkstart.py < commands.json`.

One interpreter imports the console-script entry points once, then forks one child per command
line (all at once): each child is a real process that runs the entry point's `main(argv)` as
the console script would (its stdout and stderr to a file, an uncaught exception printed as a
traceback with exit 1), without paying the imports again. Input: the JSON object
{"commands": [argv, ...], "timeout": s} (argv[0] the executable's name); output: a JSON list of
[exit status, output] in the same order; a child still running after `timeout` s is killed.
"""

import json
import os
import signal
import sys
import tempfile
import time
from importlib.metadata import entry_points

from cabrig_study.launch.zygote import run_script


def child(main, argv: list[str], out_fd: int) -> None:
    os.dup2(out_fd, 1)
    os.dup2(out_fd, 2)
    os._exit(run_script(lambda: main(argv), argv))


def run(commands: list[list[str]], timeout: float) -> list[tuple[int, str]]:
    scripts = {e.name: e for e in entry_points(group="console_scripts")}
    mains = {argv[0]: scripts[argv[0]].load() for argv in commands}  # the imports, once
    children = []
    for argv in commands:
        out = tempfile.TemporaryFile()
        pid = os.fork()
        if pid == 0:
            child(mains[argv[0]], argv, out.fileno())
        children.append((pid, out))
    end = time.monotonic() + timeout
    results = []
    for pid, out in children:
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if time.monotonic() > end:
                os.kill(pid, signal.SIGKILL)
                _, status = os.waitpid(pid, 0)
                break
            time.sleep(0.02)
        out.seek(0)
        results.append((os.waitstatus_to_exitcode(status), out.read().decode(errors="replace")))
    return results


if __name__ == "__main__":
    request = json.load(sys.stdin)
    print(json.dumps(run(request["commands"], request.get("timeout", 60.0))))
