"""rig.sh --realtime --rt-priority N (cabrig_common.rtsched): the 400 Hz loop's node processes
under SCHED_FIFO N, the recorder not; refused with a clear error where the OS does not allow it.
"""

import os
import shutil
import subprocess

import pytest
from conftest import REPO, reaped, wait_for

from cabrig_common import procs, rtsched
from cabrig_study.launch.nodes import commands
from cabrig_study.launch.options import RigArgError, parse

RIG = str(REPO / "scripts" / "rig.sh")
ALLOWED = rtsched.refusal(10) is None
needs_fifo = pytest.mark.skipif(not ALLOWED, reason=f"{rtsched.refusal(10)}")


def _argv(tmp_path, *extra):
    return ["--scenario", "less", "--controller", "skyhook_active_c20", "--controller",
            "passive", "--bag", str(tmp_path / "b"), *extra]


def test_priority_checked_before_anything_starts(tmp_path):
    for extra, message in ((("--rt-priority", "10"), "--rt-priority needs --realtime"),
                           (("--realtime", "--rt-priority", "99"), "an integer in 1 .. 98"),
                           (("--realtime", "--rt-priority", "x"), "an integer in 1 .. 98")):
        with pytest.raises(RigArgError, match=message):
            parse(_argv(tmp_path, *extra))


@needs_fifo
def test_the_loop_nodes_get_the_priority_and_the_recorder_does_not(tmp_path):
    cmds = commands(parse(_argv(tmp_path, "--realtime", "--rt-priority", "10",
                                "--standalone-controllers", "--switch", "1:passive")))
    got = {c.label: c.rt_priority for c in cmds}
    assert got == {"recorder": 0, "skyhook_active_c20": 10, "passive": 10, "road_rig": 10,
                   "controller_select": 0, "plant": 10}  # the mux in the plant's process
    cmds = commands(parse(_argv(tmp_path, "--realtime", "--rt-priority", "10",
                                "--standalone-mux")))
    assert {c.label: c.rt_priority for c in cmds} == {"recorder": 0, "damper_mux": 10,
                                                      "road_rig": 10, "plant": 10}
    assert {c.rt_priority for c in commands(parse(_argv(tmp_path, "--realtime")))} == {0}


def _userns_works() -> bool:
    return shutil.which("unshare") is not None and subprocess.run(
        ["unshare", "-U", "-r", "true"], capture_output=True).returncode == 0


@pytest.mark.skipif(not _userns_works(), reason="no user namespaces (unshare -U -r)")
def test_refused_where_the_os_does_not_allow_it(tmp_path):
    """In a user namespace even root lacks CAP_SYS_NICE: rig.sh exits 2 before any node."""
    p = subprocess.run(["unshare", "-U", "-r", RIG, *_argv(tmp_path, "--realtime",
                                                           "--rt-priority", "10")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stdout + p.stderr
    assert "the OS refuses SCHED_FIFO priority 10" in p.stderr, p.stderr
    assert "ulimit -r" in p.stderr and not (tmp_path / "b").exists()


def _policy(pid: int) -> tuple[int, int] | None:
    try:
        return os.sched_getscheduler(pid), os.sched_getparam(pid).sched_priority
    except ProcessLookupError:
        return None


@needs_fifo
@pytest.mark.graph
@pytest.mark.parametrize(("fork", "mux", "loop"), [  # forked by the zygote / console scripts
    ("1", (), ("plant_with_mux", "road_rig_node")),
    ("0", ("--standalone-mux",), ("plant_node", "damper_mux", "road_rig_node"))])
def test_a_realtime_run_under_sched_fifo(ros_domain, tmp_path, fork, mux, loop):
    """Each node process of the loop and every thread in it (Fast DDS's too) is SCHED_FIFO 10
    while the run goes; the recorder's are not; the run completes with its bag."""
    seen = {}
    with reaped(subprocess.Popen([RIG, *_argv(tmp_path, "--realtime", "--rt-priority", "10",
                                              "--duration", "3", "--quiet", *mux)],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                 env=dict(os.environ, CABRIG_FORK=fork))) as rig:
        plant_log = tmp_path / "b.logs" / "plant.log"
        assert wait_for(lambda: plant_log.exists() and "inputs present" in plant_log.read_text(),
                        90)
        for pid in procs.descendants(rig.pid)[1:]:
            try:
                with open(f"/proc/{pid}/comm") as f:
                    comm = f.read().strip()
                threads = [int(t) for t in os.listdir(f"/proc/{pid}/task")]
            except OSError:  # a transient process of rig.sh's (its sleep)
                continue
            seen[comm] = {_policy(t) for t in threads} - {None}
            seen[comm + " threads"] = len(threads)
        out, _ = rig.communicate(timeout=120)
    assert rig.returncode == 0, out[-3000:]
    fifo = {(os.SCHED_FIFO, 10)}
    for node in loop:
        assert seen[node] == fifo and seen[node + " threads"] > 3, (node, seen)
    assert seen["bag_recorder_no"] == {(os.SCHED_OTHER, 0)}, seen
    assert (tmp_path / "b" / "metadata.yaml").is_file()
