"""SIGKILL of every node kind under scripts/rig.sh (issue 14), and what must survive it.

One lockstep rig.sh run per case, all started at once by a module fixture (each in a ROS domain
of its own); each victim is killed once the recorder has acknowledged `at` s of sim time
(DIR/recorder_progress). The tests read only rig.sh's documented interface (exit status,
summary lines, DIR/logs/, DIR/logs/events.log) and the bag:
- the active controller, then a standby one (neither the fallback): events, the run completes
  (exit 0), the summary and events.log list both with their times; the mux forwards the
  fallback's command for the very step the active one left unanswered: a command for every
  state, no plant timeout, no fail-safe step;
- the fallback, the plant (with the recorder composed into its process, rig.sh's default), the
  road rig, the mux, the recorder (a process of its own, --standalone-recorder): the run fails
  (exit 1) and the summary names the dead node;
- every case: the bag holds a gap-free prefix of the run up to the kill, readable as rig.sh
  left it or, when the process holding the bag died, after `comfort_eval repair` (which reports
  the acknowledged steps it could not recover); no process of the run outlives rig.sh; none of
  the Fast DDS shared-memory files
  the run's processes held is left once stale ones are cleaned (`fastdds shm clean`), but
  ports that a live process of another test listens on too.
"""

import os
import signal
import subprocess
import threading
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from conftest import REPO, DomainClaim, wait_for

from cabrig_common import dds, names, procs
from cabrig_common.names import DT_NS
from comfort_eval.bag import BagError, BagReader, read_progress, repair

pytestmark = pytest.mark.graph
# rig.sh's name of each node in its summary and DIR/logs/<name>.log (controllers: the preset)
LABEL = {"plant_with_recorder": "plant", "road_rig_node": "road_rig",
         "bag_recorder_node": "recorder", "damper_mux": "damper_mux"}
BAG_HOLDERS = ("plant_with_recorder", "bag_recorder_node")  # killed: the bag is left unclosed


@dataclass(frozen=True)
class Case:
    controllers: tuple  # --controller options (the first active, passive the fallback)
    kills: tuple  # (victim: executable or controller preset, at: s of sim time acknowledged)
    duration: float = 30.0  # s of sim time (a failed run ends long before); a run that must
    # survive its kills gets seconds of sim time after them: the snapshot before a kill scans
    # /proc, which takes a second or more on a loaded machine while the graph runs on
    step_timeout: float = 2.0  # rig.sh --step-timeout (the mux's command_timeout is half of it);
    # a surviving run gets the margin six loaded graphs on two cores need between the mux's
    # fallback and the plant's timeout (CI once saw the plant time out at 2 s)
    standalone_recorder: bool = False  # rig.sh --standalone-recorder


CASES = {
    "controllers": Case(("skyhook_active_c20", "lqr_q10", "passive"),
                        (("skyhook_active_c20", 0.5), ("lqr_q10", 1.0)), duration=8.0,
                        step_timeout=6.0),
    "fallback": Case(("skyhook_active_c20", "passive"), (("passive", 0.5),)),
    **{exe: Case(("passive",), ((exe, 0.5),), standalone_recorder=exe == "bag_recorder_node")
       for exe in ("plant_with_recorder", "road_rig_node", "damper_mux", "bag_recorder_node")},
}
FAILING = [c for c in CASES if c != "controllers"]


@dataclass
class Run:
    case: Case
    bag: Path
    returncode: int | None = None
    out: str = ""
    acknowledged: list = field(default_factory=list)  # ns acknowledged at each kill
    log: Path | None = None  # rig.sh's output
    claim: DomainClaim | None = None  # its ROS domain
    graph: set = field(default_factory=set)  # identities of the run's processes
    shm: set = field(default_factory=set)  # Fast DDS lock files they held
    error: str = ""


def victim_pid(root: int, victim: str) -> int | None:
    for pid in procs.descendants(root)[1:]:
        argv = procs.cmdline(pid)
        if procs.node_name(argv) == victim or (victim in LABEL and procs.runs(argv, victim)):
            return pid
    return None


def snapshot(run: Run, root: int) -> None:
    """Every process of the run now, and the shared-memory files each holds."""
    for pid in procs.descendants(root):
        ident = procs.identity(pid)
        if ident is not None:
            run.graph.add(ident)
            run.shm |= procs.shm_files_locked_by(pid)


def start(run: Run, domain: int) -> subprocess.Popen:
    """Start the case's rig.sh run (its output to a file beside the bag)."""
    c = run.case
    cmd = [str(REPO / "scripts" / "rig.sh"), "--scenario", "less", "--duration", f"{c.duration:g}",
           "--step-timeout", f"{c.step_timeout:g}", "--timeout", "600", "--quiet",
           "--bag", str(run.bag)]
    for name in c.controllers:
        cmd += ["--controller", name]
    if any(victim in c.controllers for victim, _ in c.kills):  # a controller process to kill
        cmd.append("--standalone-controllers")
    if c.standalone_recorder:
        cmd.append("--standalone-recorder")
    run.log = run.bag.parent / f"{run.bag.name}.rig.out"
    with open(run.log, "w") as out:
        return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True,
                                # CABRIG_FORK=0: every node its own command line (victims)
                                env=dict(os.environ, ROS_DOMAIN_ID=str(domain),
                                         CABRIG_FORK="0"))


def drive(run: Run, rig: subprocess.Popen) -> None:
    """Kill each victim of the run at its time, wait for rig.sh's end."""
    try:
        for victim, at in run.case.kills:
            if not wait_for(lambda at=at: rig.poll() is not None
                            or (read_progress(run.bag) or -1) >= at * 1e9, 540, 0.05):
                run.error = f"no progress to {at} s within 540 s"
            pid = victim_pid(rig.pid, victim)
            if rig.poll() is not None or run.error or pid is None:
                run.error = run.error or f"rig.sh ended or no {victim} before the kill"
                break
            snapshot(run, rig.pid)
            os.kill(pid, signal.SIGKILL)
            run.acknowledged.append(read_progress(run.bag))
        run.returncode = rig.wait(660)
    finally:
        if rig.poll() is None:
            os.killpg(rig.pid, signal.SIGINT)  # rig.sh stops the nodes it started
            rig.wait(60)
        run.out = run.log.read_text()


def start_runs(tmp: Path) -> tuple[dict, list]:
    """Start every case's run at once (Popen here, the kills in threads); (runs, threads)."""
    runs, threads = {}, []
    for name, case in CASES.items():
        runs[name] = run = Run(case, tmp / name)
        run.claim = DomainClaim()
        rig = start(run, run.claim.domain)
        threads.append(threading.Thread(target=drive, args=(run, rig), daemon=True))
        threads[-1].start()
    return runs, threads


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out, threads = start_runs(tmp_path_factory.mktemp("kill"))
    for t in threads:
        t.join(900)
    for run in out.values():
        run.claim.release()
    dds.clean_shm()  # the killed nodes' stale segments (rig.sh's own clean is at its start)
    return out


def states(bag: Path) -> list[int]:
    return [t for _, t, _ in BagReader(bag).messages([names.STATE], raw=True)]


def check_survivors(run: Run) -> None:
    assert not run.error, run.out[-3000:]
    assert run.graph and not [i for i in run.graph if procs.alive(i)], "orphans"
    held = procs.shm_files_locked_by()  # by live processes: a port another test listens on
    assert run.shm and not [f for f in run.shm if f.exists() and f not in held], "shm left"


def check_prefix(stamps: list[int], at_ns: int) -> None:
    """A gap-free record from step 0 at least up to what the recorder had acknowledged."""
    assert stamps == [k * DT_NS for k in range(len(stamps))]
    assert stamps[-1] >= at_ns, (stamps[-1], at_ns)


def last_diagnostics(bag: Path, node: str) -> dict:
    values = {}
    for _, _, msg in BagReader(bag).messages([names.DIAGNOSTICS]):
        for st in msg.status:
            if st.name == node:
                values = {kv.key: kv.value for kv in st.values}
    return values


def test_killed_controllers_are_events_and_the_fallback_takes_the_same_step(runs):
    """SIGKILL of the active controller, then of a standby one: the run completes (before the
    hot standby: rig.sh failed the run 0.2 s after the first death)."""
    run = runs["controllers"]
    check_survivors(run)
    assert run.returncode == 0, run.out[-3000:]
    events = (run.bag / "logs" / "events.log").read_text().splitlines()
    for name, line in zip(("skyhook_active_c20", "lqr_q10"), events, strict=True):
        assert f"controller {name} died" in line and "s wall after the start" in line, events
        assert f"controller {name} died" in run.out
        float(line.split(" at ")[1].split()[0])  # the time, a number
    assert "falling back to passive" in (run.bag / "logs" / "damper_mux.log").read_text()
    stamps = states(run.bag)
    check_prefix(stamps, round(run.case.duration * 1e9))
    forwarded = {t for _, t, _ in BagReader(run.bag).messages([names.DAMPER_COMMAND], raw=True)}
    assert set(stamps[:-1]) <= forwarded  # the last state's answer may come after the end
    plant = last_diagnostics(run.bag, "plant_node")
    assert plant["timeouts"] == "0" and plant["failsafe_steps"] == "0", plant


@pytest.mark.parametrize("case", FAILING)
def test_a_killed_node_fails_the_run_and_the_bag_survives(runs, case):
    run = runs[case]
    check_survivors(run)
    assert run.returncode == 1, run.out[-3000:]
    victim = run.case.kills[0][0]
    failed = [line for line in run.out.splitlines() if "run FAILED" in line]
    assert failed and LABEL.get(victim, victim) in failed[0], run.out[-3000:]
    acknowledged = run.acknowledged[0]
    if victim not in BAG_HOLDERS:  # rig.sh stopped the bag's holder last: the bag is closed
        check_prefix(states(run.bag), acknowledged)
        return
    assert f"comfort_eval repair {run.bag}" in run.out  # rig.sh says how to recover it
    with pytest.raises(BagError, match="repair"):
        BagReader(run.bag)
    report = repair(run.bag)
    stamps = states(run.bag)
    check_prefix(stamps, 0)
    assert report.acknowledged_ns == read_progress(run.bag) >= acknowledged
    lost = read_progress(run.bag) // DT_NS - stamps[-1] // DT_NS
    assert report.lost_steps >= lost
    text = str(report)
    assert (f"lost {report.lost_steps} steps" in text) if report.lost_steps else (
        "nothing lost" in text), text
