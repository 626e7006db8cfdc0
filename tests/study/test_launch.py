"""cabrig_study.launch without a node graph: options -> RunSpec, the node command lines, and
process stopping on real (non-ROS) processes."""

import io
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass

import pytest
from conftest import REPO, reaped, wait_for

from cabrig_common import procs
from cabrig_study.launch import processes
from cabrig_study.launch.nodes import NodeCommand, bag_keeper, commands
from cabrig_study.launch.options import HelpRequested, RigArgError, parse, split


def _spec(tmp_path, *extra):
    return parse(["--scenario", "less", "--controller", "skyhook_semi_c5", "--controller",
                  "passive", "--bag", str(tmp_path / "b"), *extra])


def test_defaults_follow_the_scenario_and_the_controllers(tmp_path):
    s = _spec(tmp_path)
    assert (s.duration, s.select, s.fallback) == (20.0, "skyhook_semi_c5", "passive")
    assert (s.hw_front, s.hw_rear, s.configuration) == ("semi_active", "semi_active", "rig")
    assert s.timeout == 120 + 20 * 20 and s.step_timeout == 5 and not s.realtime
    assert s.executables == ("skyhook_controller", "passive_controller")
    lc = parse(["--scenario", "lane_change_1s", "--controller", "lqr_q10",
                "--bag", str(tmp_path / "c")])
    assert (lc.duration, lc.configuration, lc.hw_front) == (10.0, "driving", "active")


def test_equals_form_flags_and_sorted_schedule(tmp_path):
    s = _spec(tmp_path, "--switch=8:passive", "--switch", "2.5:skyhook_semi_c5", "--realtime",
              "--quiet", "--seed=7", "--step-timeout", "3", "--timeout", "99")
    assert s.schedule == ((2.5, "skyhook_semi_c5"), (8.0, "passive"))
    assert s.realtime and s.quiet and s.seed == 7 and s.step_timeout == 3 and s.timeout == 99


@pytest.mark.parametrize("argv, message", [
    (["--bogus"], "unknown option '--bogus'"),
    (["--scenario"], "--scenario needs a value"),
    (["--scenario", "--controller"], "--scenario needs a value"),
    (["--timeout", "soon"], "--timeout must be a positive number of seconds"),
    (["--step-timeout", "-1"], "--step-timeout must be a positive number of seconds"),
    (["--timeout", "inf"], "--timeout must be a positive number of seconds"),
    (["--step-timeout", "1e308"], "--step-timeout must be at most 86400 s, got '1e308'"),
    (["--timeout", "108300"], "--timeout must be at most 86400 s, got '108300'"),
])
def test_malformed_command_lines(argv, message):
    with pytest.raises(RigArgError, match=message):
        split(argv)


def test_finite_but_implausible_values_refused(tmp_path):
    with pytest.raises(RigArgError) as e:
        parse(["--scenario", "less", "--controller", "passive", "--duration", "1e300",
               "--speed", "1e308", "--seed", "9" * 30, "--bag", str(tmp_path / "b")])
    for m in ("--duration must be at most", "--speed must be at most 100",
              "--seed must be an integer in 0 .."):
        assert m in str(e.value), str(e.value)


def test_help():
    with pytest.raises(HelpRequested):
        split(["--scenario", "less", "-h"])


def test_every_problem_at_once(tmp_path):
    (tmp_path / "exists").mkdir()
    with pytest.raises(RigArgError) as e:
        parse(["--scenario", "less", "--controller", "passive", "--controller", "passive",
               "--seed", "-3", "--speed", "nan", "--configuration", "moon",
               "--params-file", str(tmp_path / "none.yaml"), "--bag", str(tmp_path / "exists")])
    lines = str(e.value).splitlines()
    for m in ("each --controller may be given once", "--seed must be an integer in 0 ..",
              "--speed must be a positive number", "unknown vehicle configuration 'moon'",
              "does not exist", "already exists"):
        assert any(m in ln for ln in lines), (m, lines)


def test_node_command_lines(tmp_path):
    s = _spec(tmp_path, "--switch", "5:passive", "--seed", "3", "--speed", "15",
              "--standalone-controllers", "--standalone-recorder")
    cmds = commands(s)
    assert bag_keeper(cmds) == "recorder"
    assert [c.label for c in cmds] == ["recorder", "damper_mux", "skyhook_semi_c5", "passive",
                                       "road_rig", "controller_select", "plant"]
    by = {c.label: " ".join(c.argv(False)) for c in cmds}
    lock = "-p mode:=lockstep -p use_sim_time:=true"
    assert all(lock in a for a in by.values())
    assert f"-p bag:={s.bag}" in by["recorder"]
    assert ("-p wait_for_topics:=['/cab/suspension/state', '/road/posts', '/driver/steering', "
            "'/cab/damper/command', '/cab/controllers/skyhook_semi_c5/command', "
            "'/cab/controllers/passive/command', '/cab/controller/select']") in by["recorder"]
    assert ("-p controllers:=['skyhook_semi_c5', 'passive'] -p initial:=skyhook_semi_c5 "
            "-p fallback:=passive -p command_timeout:=2.5") in by["damper_mux"]
    assert by["skyhook_semi_c5"].startswith("skyhook_controller --ros-args")
    assert "-r __node:=skyhook_semi_c5 -p preset:=skyhook_semi_c5" in by["skyhook_semi_c5"]
    assert "-p scenario:=less -p seed:=3 -p speed:=15" in by["road_rig"]
    assert "-p schedule:=['5:passive'] -p subscribers:=2" in by["controller_select"]
    assert ("-p duration:=20 -p hardware_front:=semi_active -p hardware_rear:=semi_active "
            "-p configuration:=rig -p state_subscribers:=4 -p speed:=15 -p step_timeout:=5 "
            "-p wait_for_recorder:=true") in by["plant"]
    assert cmds[-1].argv(True)[:4] == ["ros2", "run", "cab_plant", "plant_node"]


def test_controllers_in_the_mux_and_the_recorder_with_the_plant_by_default(tmp_path):
    s = _spec(tmp_path, "--switch", "5:passive")
    cmds = commands(s)
    assert [c.label for c in cmds] == ["damper_mux", "road_rig", "controller_select", "plant"]
    assert bag_keeper(cmds) == "plant"
    by = {c.label: " ".join(c.argv(False)) for c in cmds}
    assert ("-p controllers:=['skyhook_semi_c5', 'passive'] -p initial:=skyhook_semi_c5 "
            "-p fallback:=passive -p hosted:=['skyhook_semi_c5', 'passive']") in by["damper_mux"]
    assert by["plant"].startswith("plant_with_recorder --ros-args -p mode:=lockstep")
    assert cmds[-1].argv(True)[:4] == ["ros2", "run", "cabrig_study", "plant_with_recorder"]
    assert "-p state_subscribers:=2 " in by["plant"]  # the mux and the recorder
    assert "-p wait_for_recorder:=true " in by["plant"]  # the same back-pressure
    assert f"-p bag:={s.bag} " in by["plant"]
    # the recorder still waits for (and records) each controller's command topic
    assert "'/cab/controllers/passive/command'" in by["plant"]


def test_realtime_command_lines(tmp_path):
    """Realtime: the recorder its own process (in the plant's it holds up the 400 Hz timer),
    the mux with its hosted controllers in the plant's (plant_with_mux) unless
    --standalone-mux; the same parameters either way."""
    cmds = commands(_spec(tmp_path, "--realtime"))
    assert [c.label for c in cmds] == ["recorder", "road_rig", "plant"]
    by = {c.label: " ".join(c.argv(False)) for c in cmds}
    assert all("-p mode:=realtime -p use_sim_time:=false" in a for a in by.values())
    assert "step_timeout" not in by["plant"] and "command_timeout" not in by["plant"]
    assert bag_keeper(cmds) == "recorder" and by["plant"].startswith("plant_with_mux ")
    assert cmds[-1].argv(True)[:4] == ["ros2", "run", "cabrig_study", "plant_with_mux"]
    mux = ("-p controllers:=['skyhook_semi_c5', 'passive'] -p initial:=skyhook_semi_c5 "
           "-p fallback:=passive -p hosted:=['skyhook_semi_c5', 'passive']")
    assert by["plant"].endswith("-p wait_for_recorder:=false " + mux)
    assert "-p state_subscribers:=2 " in by["plant"]  # the mux and the recorder
    alone = commands(_spec(tmp_path, "--realtime", "--standalone-mux"))
    assert [c.label for c in alone] == ["recorder", "damper_mux", "road_rig", "plant"]
    by = {c.label: " ".join(c.argv(False)) for c in alone}
    assert mux in by["damper_mux"] and by["plant"].startswith("plant_node ")
    assert by["plant"].endswith("-p wait_for_recorder:=false")
    with pytest.raises(RigArgError, match="--standalone-mux needs --realtime"):
        _spec(tmp_path, "--standalone-mux")


@dataclass(frozen=True)
class _PythonCommand(NodeCommand):
    code: str = ""

    def argv(self, use_ros2):
        return [sys.executable, "-c", self.code]


def test_stop_interrupts_then_kills_what_ignores_sigint(tmp_path):
    """Real processes in their own groups: one ends on SIGINT, one ignores it and is killed
    after the timeout; a grandchild in the group goes too."""
    def start(label, code):
        return processes.NodeProcess(_PythonCommand(label, "none", "python", (), code=code),
                                     tmp_path, {}, False)

    polite = start("polite", "import time\ntime.sleep(60)")
    stubborn = start("stubborn", "import signal, subprocess, sys, time\n"
                     "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
                     "subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])\n"
                     "print('ready', flush=True)\ntime.sleep(60)")
    deadline = time.monotonic() + 20
    while "ready" not in (tmp_path / "stubborn.log").read_text() and time.monotonic() < deadline:
        time.sleep(0.05)
    err = io.StringIO()
    t0 = time.monotonic()
    processes.stop([polite, stubborn], 1.0, err)
    assert polite.returncode == -signal.SIGINT or polite.returncode == 1  # KeyboardInterrupt
    assert stubborn.returncode == -signal.SIGKILL
    assert "stubborn did not stop within 1 s; killing it" in err.getvalue()
    assert time.monotonic() - t0 < 10
    deadline = time.monotonic() + 5  # the grandchild (reparented) is reaped by init
    while time.monotonic() < deadline:
        left = subprocess.run(["pgrep", "-g", str(stubborn.pid)], capture_output=True)
        if left.returncode == 1:
            break
        time.sleep(0.1)
    assert left.returncode == 1, left.stdout  # no process left in its group


@pytest.mark.graph
def test_interrupt_stops_every_node_and_closes_the_bag(ros_domain, tmp_path):
    """SIGINT to rig.sh mid-run: exit 130, every node it started gone, the bag closed."""
    bag = tmp_path / "bag"
    with reaped(subprocess.Popen([str(REPO / "scripts" / "rig.sh"), "--scenario", "less",
                                  "--controller", "passive", "--duration", "60", "--quiet",
                                  "--bag", str(bag)], stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, text=True)) as rig:
        plant_log = tmp_path / "bag.logs" / "plant.log"
        assert wait_for(lambda: plant_log.exists() and "inputs present" in plant_log.read_text(),
                        90)
        nodes = procs.descendants(rig.pid)[1:]   # the zygote and the nodes it forked
        names = sorted(_comm(p) for p in nodes)   # /proc/<pid>/comm: 15 characters at most
        zygote = [n for n in names if n.startswith("python")]
        assert len(zygote) == 1 and [n for n in names if n not in zygote] == [
            "damper_mux", "plant_with_reco", "road_rig_node"], names  # passive: hosted by the
        # mux, the recorder composed with the plant
        rig.send_signal(signal.SIGINT)
        out, _ = rig.communicate(timeout=90)
    assert rig.returncode == 130, out[-3000:]
    assert "interrupted; stopping the nodes" in out
    assert not [p for p in nodes if os.path.exists(f"/proc/{p}")]
    assert (bag / "metadata.yaml").is_file() and (bag / "logs" / "plant.log").is_file()


def _comm(pid):
    with open(f"/proc/{pid}/comm") as f:
        return f.read().strip()


def test_forked_nodes_report_their_exit_and_log(ros_domain, tmp_path):
    """Nodes forked by the zygote: each exit status arrives (as Popen's), each node's output is
    in its log, the zygote ends after the last; CABRIG_FORK=0 or a ros2 CLI: no forking."""
    cmds = [NodeCommand("mux", "cab_controller", "damper_mux", ("-p", "controllers:=5")),
            NodeCommand("ctl", "cab_controller", "passive_controller", ("-p", "preset:=lqr_q1"))]
    nodes = processes.start_forked(cmds, tmp_path, dict(os.environ))
    assert [n.label for n in nodes] == ["mux", "ctl"] and len({n.pid for n in nodes}) == 2
    for n in nodes:
        n.wait()
        assert n.returncode == 2 and not n.alive()
    assert "error: invalid parameters" in (tmp_path / "mux.log").read_text()
    assert "unknown passive_controller preset 'lqr_q1'" in (tmp_path / "ctl.log").read_text()
    assert nodes[0]._zygote.popen.returncode == 0
    assert processes.forking({}, False) and not processes.forking({"CABRIG_FORK": "0"}, False)
    assert not processes.forking({}, True)
