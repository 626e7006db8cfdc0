"""Fault injection on real node processes (issue 14): bad start-up values, single implausible
messages, floods (SIGKILLs under rig.sh: test_kill.py). Each failed on the code before the fix.
"""

import json
import math
import os
import subprocess
import sys
import time

import pytest
from conftest import REPO, NodeProcesses, wait_for
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from rosutil import TestNode
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from cabrig_common import msgs, names, qos
from cabrig_common.names import DT_NS

pytestmark = pytest.mark.graph
NS = 1_000_000_000
FORKSTART = REPO / "tests" / "forkstart.py"
A = [100.0, 200.0, 300.0, 400.0]
P = [10.0, 20.0, 30.0, 40.0]

# (executable, parameter, value): each a wrong type or a value out of range, every executable
# (cases that were refused before, e.g. a string for a gain, are in the packages' own tests)
BAD_START = [
    ("plant_node", "cab.m_c", "abc"),  # before: traceback, exit 1
    ("plant_node", "hardware_front", "5"),  # before: traceback, exit 1
    ("plant_node", "duration", "1e300"),  # before: accepted
    ("plant_node", "stale_after", "1e308"),  # before: accepted, stale check off
    ("damper_mux", "controllers", "5"),  # before: traceback, exit 1
    ("damper_mux", "stale_after", "1e308"),
    ("bag_recorder_node", "bag", "/proc/nope/x"),  # before: traceback, exit 1
    ("bag_recorder_node", "topics", "5"),
    ("bag_recorder_node", "flush_after", "1e300"),
    ("skyhook_controller", "c_sky", "1e308"),  # before: accepted
    ("lqr_controller", "r_scale", "1e9"),
    ("passive_controller", "stamp_window", "0.0"),
    ("modal_skyhook_controller", "c_heave", "1e9"),
    ("road_rig_node", "seed", "abc"),
    ("controller_select", "timeout", "1e300"),
    ("comfort_monitor_node", "window_s", "1e300"),
]


@pytest.fixture(scope="module")
def start_results():
    """Run every BAD_START case at once, each a process of its own (tests/forkstart.py: the
    imports paid once); (exit status, output) by case."""
    # a domain outside the ros_domain fixture's 1 ... 200 (module scope: one for all cases)
    domain = str(201 + os.getpid() % 31)
    env = {**os.environ, "ROS_DOMAIN_ID": domain, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    commands = [[exe, "--ros-args", "-p", f"{key}:={value}"] for exe, key, value in BAD_START]
    done = subprocess.run([sys.executable, str(FORKSTART)], env=env, capture_output=True,
                          text=True, timeout=600,
                          input=json.dumps({"commands": commands, "timeout": 300}))
    assert done.returncode == 0, done.stderr[-3000:]
    return dict(zip(BAD_START, json.loads(done.stdout), strict=True))


@pytest.mark.parametrize("case", BAD_START, ids=lambda c: f"{c[0]}-{c[1]}={c[2]}")
def test_every_wrong_start_value_is_error_exit_2(start_results, case):
    code, out = start_results[case]
    assert code == 2 and "error:" in out and "Traceback" not in out, out[-2000:]
    assert case[1] in out, out[-2000:]


class MuxRig:
    """The test plays the plant (state, /clock) and two controllers; observes the mux."""

    def __init__(self):
        self.t = TestNode("reliability_mux")
        n = self.t.node
        self.state = n.create_publisher(JointState, names.STATE, qos.STREAM)
        self.clock = n.create_publisher(Clock, names.CLOCK, qos.STREAM)
        self.select = n.create_publisher(String, names.CONTROLLER_SELECT, qos.EVENTS)
        self.cmd = {c: n.create_publisher(JointState, names.controller_command_topic(c),
                                          qos.STREAM) for c in ("passive", "ctl_a")}
        self.t.collect(JointState, names.DAMPER_COMMAND, qos.STREAM)
        self.t.collect(String, names.CONTROLLER_ACTIVE, qos.LATCHED)
        self.t.collect(DiagnosticArray, names.DIAGNOSTICS, qos.EVENTS)

    def ready(self, proc, active="ctl_a"):
        def up():
            assert proc.poll() is None
            got = self.t.messages(names.CONTROLLER_ACTIVE)
            return (self.state.get_subscription_count() > 0
                    and self.t.node.count_publishers(names.DAMPER_COMMAND) > 0
                    and got and got[-1].data == active)
        assert wait_for(up, 30)
        time.sleep(qos.MATCH_SETTLE_S)

    def command(self, name, ns, effort):
        m = JointState(name=list(names.CORNERS), effort=effort)
        m.header.stamp = msgs.from_ns(ns)
        self.cmd[name].publish(m)

    def step_at(self, ns, **commands):
        self.clock.publish(Clock(clock=msgs.from_ns(ns)))
        self.state.publish(msgs.joint_state(names.STATE_NAMES, ns, [0.0] * 8, [0.0] * 8))
        for name, effort in commands.items():
            self.command(name, ns, effort)

    def forwarded(self):
        return {msgs.to_ns(m.header.stamp): list(m.effort)
                for m in self.t.messages(names.DAMPER_COMMAND)}

    def step(self, k, timeout=10.0):
        self.step_at(k * DT_NS, passive=P, ctl_a=A)
        assert wait_for(lambda: k * DT_NS in self.forwarded(), timeout), f"no command for {k}"
        return self.forwarded()[k * DT_NS]

    def diag(self):
        return [(s.message, {kv.key: kv.value for kv in s.values})
                for m in self.t.messages(names.DIAGNOSTICS) for s in m.status
                if s.name == "damper_mux"]

    def close(self):
        self.t.close()


@pytest.fixture
def mux_rig(ros_domain):
    r = MuxRig()
    yield r
    r.close()


def start_mux(nodes, **params):
    p = {"controllers": "[passive, ctl_a]", "initial": "ctl_a", "crossfade_time": 0.0,
         "use_sim_time": True, **params}
    return nodes.start("damper_mux", params=p)


def test_lockstep_mux_survives_bad_states_selects_and_floods(nodes: NodeProcesses, mux_rig):
    mux = start_mux(nodes, command_timeout=2.0)
    mux_rig.ready(mux)
    for k in range(3):
        assert mux_rig.step(k) == A
    # one state stamped 2e9 s (before: the mux ignored every later state; the run hung)
    mux_rig.step_at(2_000_000_000 * NS)
    for k in range(3, 6):
        assert mux_rig.step(k) == A
    # NAME@1e308 (before: OverflowError, the mux died), passive@1e10, a 10 kB request
    for text in ("passive@1e308", "passive@1e10", "x" * 10_000):
        mux_rig.select.publish(String(data=text))
    assert wait_for(lambda: any(d.get("select_refused") == "3" for _, d in mux_rig.diag()), 10)
    assert any("passive@1e308" in m and "refused" in m for m, _ in mux_rig.diag())
    assert mux.poll() is None
    assert max(len(m) + sum(len(v) for v in d.values()) for m, d in mux_rig.diag()) < 2000
    # a flood on the active controller's topic: implausible stamps, then NaN for the step
    # (before: the 200-deep queue overflowed, the real command was lost: stall, fallback)
    for k in range(6, 10):
        for i in range(1500):
            mux_rig.command("ctl_a", (10_000 + i) * DT_NS, [2500.0] * 4)
        assert mux_rig.step(k) == A
    # a NaN burst on the fallback's topic after its valid command, the active one silent
    # (before: the NaNs displaced the valid command: nothing to fall back to)
    mux_rig.step_at(10 * DT_NS, passive=P)
    for _ in range(500):
        mux_rig.command("passive", 10 * DT_NS, [math.nan] * 4)
    assert wait_for(lambda: 10 * DT_NS in mux_rig.forwarded(), 10)
    assert mux_rig.forwarded()[10 * DT_NS] == P
    assert all(e == A for s, e in mux_rig.forwarded().items() if s < 10 * DT_NS)
    assert wait_for(lambda: any("refused.ctl_a.future" in d for _, d in mux_rig.diag()), 5)
    assert wait_for(lambda: any("rate_hz.ctl_a" in d for _, d in mux_rig.diag()), 5)


def test_realtime_future_command_does_not_latch(nodes: NodeProcesses, mux_rig):
    mux = start_mux(nodes, mode="realtime", use_sim_time=False, stale_after=0.1)
    mux_rig.ready(mux)

    def run(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            mux_rig.step_at(time.time_ns(), passive=P, ctl_a=A)
            time.sleep(DT_NS * 1e-9)

    run(0.3)
    mux_rig.command("ctl_a", time.time_ns() + 3600 * NS, [2500.0] * 4)  # before: latched
    mark = time.time_ns()
    run(0.5)
    later = {s: e for s, e in mux_rig.forwarded().items() if s > mark}
    assert len(later) > 20 and all(e == A for e in later.values())
    assert all(s < time.time_ns() for s in mux_rig.forwarded())
    assert wait_for(lambda: any("refused (future)" in m for m, _ in mux_rig.diag()), 5)


def test_plant_refuses_progress_of_unpublished_steps(nodes: NodeProcesses, ros_domain):
    """A recorder progress stamped 2e9 s must not lift the back-pressure (before: the plant ran
    ahead of the recorder without limit)."""
    t = TestNode("fake_rig")
    try:
        n = t.node
        road = n.create_publisher(JointState, names.ROAD_POSTS, qos.STREAM_HISTORY)
        steer = n.create_publisher(JointState, names.STEERING, qos.STREAM_HISTORY)
        cmd = n.create_publisher(JointState, names.DAMPER_COMMAND, qos.STREAM)
        progress = n.create_publisher(Clock, names.RECORDER_PROGRESS, qos.EVENTS)
        states = []

        def answer(msg):
            states.append(msgs.to_ns(msg.header.stamp))
            cmd.publish(msgs.joint_state(names.CORNERS, states[-1], effort=[0.0] * 4))

        n.create_subscription(JointState, names.STATE, answer, qos.STREAM)
        for k in range(60):
            road.publish(msgs.joint_state(names.POST_NAMES, k * DT_NS, [0.0] * 4, [0.0] * 4))
            steer.publish(msgs.joint_state(names.STEERING_NAMES, k * DT_NS, [0.0]))
        proc = nodes.start("plant_node", params={"wait_for_recorder": True,
                                                 "recorder_max_lead": 10, "duration": 0.1})
        assert wait_for(lambda: len(states) == 10, 60), nodes.output(proc)[-2000:]
        progress.publish(Clock(clock=msgs.from_ns(2_000_000_000 * NS)))
        assert not wait_for(lambda: len(states) > 10, 1.5), "progress 2e9 s lifted the hold"
        progress.publish(Clock(clock=msgs.from_ns(9 * DT_NS)))  # a real one
        assert wait_for(lambda: len(states) == 20, 10)
        assert proc.poll() is None
    finally:
        t.close()


def test_road_rig_ignores_a_clock_far_ahead(nodes: NodeProcesses, ros_domain):
    """/clock stamped 2e9 s must not make the road rig publish 8e11 samples (before: it hung
    publishing); the real clock goes on."""
    t = TestNode("fake_plant")
    try:
        n = t.node
        clock = n.create_publisher(Clock, names.CLOCK, qos.STREAM)
        t.collect(JointState, names.ROAD_POSTS, qos.STREAM_HISTORY)
        t.collect(JointState, names.STEERING, qos.STREAM_HISTORY)
        rig = nodes.start("road_rig_node", params={"use_sim_time": True, "lookahead_steps": 10})
        assert wait_for(lambda: len(t.messages(names.ROAD_POSTS)) == 11, 60), nodes.output(rig)
        clock.publish(Clock(clock=msgs.from_ns(2_000_000_000 * NS)))
        clock.publish(Clock(clock=msgs.from_ns(5 * DT_NS)))
        assert wait_for(lambda: len(t.messages(names.ROAD_POSTS)) == 16, 10)
        assert not wait_for(lambda: len(t.messages(names.ROAD_POSTS)) > 16, 1.0)
        assert rig.poll() is None
    finally:
        t.close()


def test_controller_answers_only_plausible_states(nodes: NodeProcesses, ros_domain):
    """Lockstep controller: a state far ahead of /clock, one far behind it (mid-run) and a
    repeat are not answered (before: each was answered, the past one reset the filters, the
    future one gave a command the mux would latch in realtime)."""
    t = TestNode("fake_plant_ctl")
    try:
        n = t.node
        clock = n.create_publisher(Clock, names.CLOCK, qos.STREAM)
        state = n.create_publisher(JointState, names.STATE, qos.STREAM)
        topic = names.controller_command_topic("lqr_q10")
        t.collect(JointState, topic, qos.STREAM)
        ctl = nodes.start("lqr_controller", params={"use_sim_time": True, "preset": "lqr_q10"})
        v = [0.1, -0.1, 0.2, 0.05, 0.0, 0.0, 0.0, 0.0]

        def send(k_clock, stamp):
            clock.publish(Clock(clock=msgs.from_ns(k_clock * DT_NS)))
            time.sleep(0.01)
            state.publish(msgs.joint_state(names.STATE_NAMES, stamp, [0.0] * 8, v))

        assert wait_for(lambda: state.get_subscription_count() > 0
                        and n.count_publishers(topic) > 0, 60), nodes.output(ctl)
        k = 0
        while not t.messages(topic) and k < 400:  # probe until the match completes
            send(k, k * DT_NS)
            k += 1
            time.sleep(0.05)
        assert t.messages(topic), nodes.output(ctl)
        time.sleep(0.3)
        k += 100
        for bad in (k * DT_NS + 3600 * NS, 0):  # far ahead; far behind the clock
            send(k, bad)
        send(k, k * DT_NS)
        send(k, k * DT_NS)  # a repeat
        send(k + 1, (k + 1) * DT_NS)
        assert wait_for(lambda: msgs.to_ns(t.messages(topic)[-1].header.stamp)
                        == (k + 1) * DT_NS, 10)
        time.sleep(0.3)
        got = [msgs.to_ns(m.header.stamp) for m in t.messages(topic)]
        assert got[-2:] == [k * DT_NS, (k + 1) * DT_NS] and 0 not in got[1:], got[-5:]
        assert all(s < 3600 * NS for s in got)
    finally:
        t.close()


def test_realtime_plant_refuses_a_future_command(nodes: NodeProcesses, ros_domain):
    """Realtime plant: a command stamped +3600 s is refused and the dampers go fail-safe once
    the valid ones stop (before: it passed the stale check and held 2.5 kN for the run)."""
    t = TestNode("fake_mux_rt")
    try:
        n = t.node
        posts = n.create_publisher(JointState, names.ROAD_POSTS, qos.STREAM_HISTORY)
        steer = n.create_publisher(JointState, names.STEERING, qos.STREAM_HISTORY)
        cmd = n.create_publisher(JointState, names.DAMPER_COMMAND, qos.STREAM)
        t.collect(JointState, names.DAMPER_APPLIED, qos.STREAM)
        t.collect(DiagnosticArray, names.DIAGNOSTICS, qos.EVENTS)
        n.create_subscription(JointState, names.STATE, lambda m: None, qos.STREAM)
        plant = nodes.start("plant_node", params={"mode": "realtime", "hardware_front": "active",
                                                  "stale_after": 0.05})

        def run(seconds, effort):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                now = time.time_ns()
                posts.publish(msgs.joint_state(names.POST_NAMES, now, [0.0] * 4, [0.0] * 4))
                steer.publish(msgs.joint_state(names.STEERING_NAMES, now, [0.0]))
                if effort is not None:
                    cmd.publish(msgs.joint_state(names.CORNERS, now, effort=effort))
                time.sleep(DT_NS * 1e-9)

        assert wait_for(lambda: (run(0.1, [0.0] * 4), bool(
            t.messages(names.DAMPER_APPLIED)))[1], 60), nodes.output(plant)[-2000:]
        run(0.3, [0.0] * 4)
        cmd.publish(msgs.joint_state(names.CORNERS, time.time_ns() + 3600 * NS,
                                     effort=[2500.0] * 4))
        run(0.2, None)  # the road goes on, no more commands
        mark = len(t.messages(names.DAMPER_APPLIED))
        run(0.5, None)
        later = t.messages(names.DAMPER_APPLIED)[mark:]
        assert later and all(abs(m.effort[0]) < 2000.0 for m in later)

        def plant_diag():
            return [{kv.key: kv.value for kv in s.values}
                    for m in t.messages(names.DIAGNOSTICS) for s in m.status
                    if s.name == "plant_node"]
        assert wait_for(lambda: any(d.get("rejected_commands.future") == "1"
                                    for d in plant_diag()), 5)
        assert any(d.get("failsafe") == "True" for d in plant_diag())
    finally:
        t.close()
