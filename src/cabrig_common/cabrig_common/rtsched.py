"""Real-time scheduling of node processes (SCHED_FIFO) for realtime runs (issue 15).

As ros2_control's controller manager runs its loop under SCHED_FIFO where the OS allows it,
`scripts/rig.sh --realtime --rt-priority N` starts the nodes of the 400 Hz loop (the plant, the
mux with its hosted controllers, the road rig, standalone controllers) under SCHED_FIFO
priority N. The policy is set in the new process before the node runs, so every thread it
starts later (Fast DDS's too) inherits it. The recorder, controller_select and the launcher
keep the normal scheduler and take the CPU the loop leaves. Linux caps real-time tasks at
`kernel.sched_rt_runtime_us` of every second (95 % by default), so a runaway node cannot
lock the machine out. Outside rig.sh: `chrt -f N ros2 run ...`.
"""

import os
import subprocess
import sys

MAX_PRIORITY = 98  # 99 stays with the kernel's own real-time threads (watchdogs, migration)


def set_fifo(priority: int) -> None:
    """The calling thread (and every thread it starts afterwards) under SCHED_FIFO
    `priority`; OSError (EPERM) where the OS refuses it."""
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))


def refusal(priority: int) -> str | None:
    """None if a process of this user may run under SCHED_FIFO `priority` (tried in a child
    process), else why not."""
    if not 1 <= priority <= MAX_PRIORITY:
        return f"the SCHED_FIFO priority must be an integer in 1 .. {MAX_PRIORITY}"
    try:
        probe = subprocess.run([sys.executable, "-c", "from cabrig_common.rtsched import "
                                f"set_fifo\nset_fifo({priority})"],
                               capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        return "the check of SCHED_FIFO (a child process) did not finish within 60 s"
    if probe.returncode == 0:
        return None
    reason = (probe.stderr.strip().splitlines() or ["unknown error"])[-1]
    return (f"the OS refuses SCHED_FIFO priority {priority} ({reason}): it needs root, "
            f"CAP_SYS_NICE or an RLIMIT_RTPRIO of at least {priority} (`ulimit -r`)")
