"""plant_node as a process over real topics, with a test-side road source and command echo.

The peer in the test process answers every /cab/suspension/state with a command stamped like
the state (what damper_mux does) and keeps the road samples a few steps ahead (what
road_rig_node does), so every check below goes through the real lockstep protocol.
"""

import math
import signal
import subprocess

import numpy as np
import pytest
from conftest import BIN, wait_for
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from rosutil import TestNode
from sensor_msgs.msg import Imu, JointState

from cab_plant.hardware import Hardware
from cab_plant.params import truck_params
from cabrig_common import names, qos
from cabrig_common.msgs import from_ns, joint_state, to_ns
from cabrig_common.vehicle import load_vehicle

DT_NS = names.DT_NS
LOOKAHEAD = 20
F_CMD = 400.0  # N, the constant command of the hold/fail-safe checks
SLOW = 10.0  # s, step_timeout where a timeout would spoil the check (a loaded machine stalls)


def road_sample(k: int):
    """A deterministic road: 1.5 Hz, 10 mm sine under the left wheels, still on the right."""
    t = k * names.DT
    w = 2 * math.pi * 1.5
    z = [0.01 * math.sin(w * t), 0.0, 0.01 * math.sin(w * (t - 0.2)), 0.0]
    zdot = [0.01 * w * math.cos(w * t), 0.0, 0.01 * w * math.cos(w * (t - 0.2)), 0.0]
    return z, zdot


def skyhook(k, state: JointState) -> JointState:
    """A closed-loop command (depends on the state), so the run's result depends on the order."""
    return joint_state(names.CORNERS, k * DT_NS, effort=[-2000.0 * v for v in state.velocity[:4]])


class Peer:
    """Test-side road source and command echo over real topics."""

    def __init__(self, command=skyhook, road_until=None, sensors=False):
        self.tn = TestNode("plant_test_peer")
        node = self.tn.node
        self.command = command
        self.road_until = road_until  # last step the road source publishes (None = no end)
        self.cmd_pub = node.create_publisher(JointState, names.DAMPER_COMMAND, qos.STREAM)
        self.posts_pub = node.create_publisher(JointState, names.ROAD_POSTS, qos.STREAM_HISTORY)
        self.steer_pub = node.create_publisher(JointState, names.STEERING, qos.STREAM_HISTORY)
        self.states = []
        node.create_subscription(JointState, names.STATE, self._on_state, qos.STREAM)
        for topic in (names.DAMPER_APPLIED, names.END_STOPS):
            self.tn.collect(JointState, topic, qos.STREAM)
        self.tn.collect(DiagnosticArray, names.DIAGNOSTICS, qos.EVENTS)
        if sensors:
            self.tn.collect(Clock, names.CLOCK, qos.STREAM)
            for topic in names.IMU_TOPICS:
                self.tn.collect(Imu, topic, qos.STREAM)

    def _road(self, k: int) -> None:
        if self.road_until is not None and k > self.road_until:
            return
        z, zdot = road_sample(k)
        self.posts_pub.publish(joint_state(names.POST_NAMES, k * DT_NS, z, zdot))
        self.steer_pub.publish(joint_state(names.STEERING_NAMES, k * DT_NS, [0.0]))

    def start_road(self, timeout=20.0) -> None:
        """Once the plant's road subscriptions match, publish samples 0..LOOKAHEAD."""
        assert wait_for(lambda: self.posts_pub.get_subscription_count() > 0
                        and self.steer_pub.get_subscription_count() > 0, timeout)
        for k in range(LOOKAHEAD + 1):
            self._road(k)

    def _on_state(self, msg: JointState) -> None:
        k = to_ns(msg.header.stamp) // DT_NS
        self.states.append((to_ns(msg.header.stamp), tuple(msg.position), tuple(msg.velocity)))
        cmd = self.command(k, msg)
        if cmd is not None:
            self.cmd_pub.publish(cmd)
        self._road(k + LOOKAHEAD + 1)

    def diagnostics(self) -> dict:
        """Key values of the newest /diagnostics status of plant_node."""
        for arr in reversed(self.tn.messages(names.DIAGNOSTICS)):
            for st in arr.status:
                if st.name == "plant_node":
                    return {kv.key: kv.value for kv in st.values} | {"_message": st.message}
        return {}

    def close(self):
        if self.tn is not None:
            self.tn.close()
            self.tn = None


@pytest.fixture
def peer():
    made = []

    def make(**kw):
        made.append(Peer(**kw))
        return made[-1]

    yield make
    for p in made:
        p.close()


def run_lockstep(nodes, peer, params, command=skyhook, **peer_kw):
    p = peer(command=command, **peer_kw)
    proc = nodes.start("plant_node", params={"hardware_front": "active", **params})
    p.start_road()
    return p, proc


def test_help():
    out = subprocess.run([str(BIN / "plant_node"), "--help"], capture_output=True, text=True,
                         timeout=30)
    assert out.returncode == 0
    for name in ("mode", "duration", "hardware_front", "step_timeout", "stale_after",
                 "failsafe_after", "recorder_max_lead", "sensor_latency_steps", "cab.*"):
        assert name in out.stdout


def test_invalid_parameters_exit_2(nodes):
    proc = nodes.start("plant_node", params={"mode": "bogus", "step_timeout": -1.0,
                                             "hardware_front": "magic"})
    assert proc.wait(30) == 2
    text = nodes.output(proc)
    assert "error:" in text and "mode" in text and "step_timeout" in text
    assert "hardware_front" in text
    proc = nodes.start("plant_node", params={"cab.m_c": -1.0})  # a vehicle key the model checks
    assert proc.wait(30) == 2
    assert "error:" in nodes.output(proc) and "cab.m_c" in nodes.output(proc)


def test_lockstep_is_deterministic_and_ends_with_0(nodes, peer):
    runs = []
    for run in range(2):
        p, proc = run_lockstep(nodes, peer, {"duration": 0.25, "step_timeout": SLOW},
                               sensors=run == 0)
        assert proc.wait(60) == 0, nodes.output(proc)
        assert wait_for(lambda p=p: len(p.tn.messages(names.DAMPER_APPLIED)) == 101, 5)
        applied = [(to_ns(m.header.stamp), tuple(m.position), tuple(m.velocity), tuple(m.effort))
                   for m in p.tn.messages(names.DAMPER_APPLIED)]
        runs.append((p.states, applied))
        d = p.diagnostics()
        assert d.get("timeouts") == "0" and d.get("rejected_commands") == "0", d
        if run == 0:
            check_sensor_topics(p)
        p.close()
    (a, fa), (b, fb) = runs
    assert [s[0] for s in a] == [k * DT_NS for k in range(101)]  # t = 0 .. duration, no gap
    assert a == b  # identical stamps, positions and velocities
    assert len(fa) == 101 and fa == fb  # and damper forces
    assert any(abs(v) > 1e-4 for s in a for v in s[1][:4])  # the cab did move


def check_sensor_topics(p):
    """Every step on every topic, stamped k * DT_NS; IMUs in their frames, reading +g at rest."""
    want = [k * DT_NS for k in range(101)]
    assert wait_for(lambda: len(p.tn.messages(names.IMU_FRONT_AXLE)) == 101, 5)
    assert [to_ns(m.clock) for m in p.tn.messages(names.CLOCK)] == want
    for topic in (names.DAMPER_APPLIED, names.END_STOPS, *names.IMU_TOPICS):
        assert [to_ns(m.header.stamp) for m in p.tn.messages(topic)] == want, topic
    frames = {m.header.frame_id for t in names.IMU_TOPICS for m in p.tn.messages(t)}
    assert frames == {"cab_imu_b_pillar", "cab_imu_floor_front_right", "cab_imu_cog",
                      "chassis_imu_cog", "chassis_imu_front_axle"}
    first = p.tn.messages(names.IMU_CAB_COG)[0]
    assert first.linear_acceleration.z == pytest.approx(9.80665, abs=1e-6)  # static: +g (REP-145)
    q = first.orientation
    assert q.x**2 + q.y**2 + q.z**2 + q.w**2 == pytest.approx(1.0)


def constant(bad_steps: dict):
    """F_CMD on every corner, except the given steps get the given (invalid) message."""

    def command(k, state):
        if k in bad_steps:
            return bad_steps[k](k)
        return joint_state(names.CORNERS, k * DT_NS, effort=[F_CMD] * 4)

    return command


def test_invalid_commands_hold_then_failsafe(nodes, peer):
    def nan(k):
        return joint_state(names.CORNERS, k * DT_NS, effort=[F_CMD, math.nan, F_CMD, F_CMD])

    def short(k):
        return joint_state(names.CORNERS, k * DT_NS, effort=[F_CMD] * 3)

    def unknown(k):
        return joint_state(("fl", "fr", "rl", "xx"), k * DT_NS, effort=[F_CMD] * 4)

    bad = {60: short, 61: unknown}  # two alone: held
    bad |= {k: nan for k in range(100, 140)}  # forty in a row: fail-safe after failsafe_after
    # the ideal actuator applies exactly what it holds (no lag, friction or damping)
    p, proc = run_lockstep(nodes, peer, {"duration": 0.45, "failsafe_after": 4,
                                         "step_timeout": SLOW, "hardware_front": "active_ideal"},
                           command=constant(bad))
    assert proc.wait(60) == 0, nodes.output(proc)
    assert wait_for(lambda: p.diagnostics().get("steps") == "180", 5)
    d = p.diagnostics()
    assert d["rejected_commands.not_finite"] == "40", d
    assert d["rejected_commands.wrong_length"] == "1"
    assert d["rejected_commands.unknown_names"] == "1"
    assert d["failsafe_count"] == "1" and d["timeouts"] == "0", d
    msgs = {to_ns(m.header.stamp) // DT_NS: m for m in p.tn.messages(names.DAMPER_APPLIED)}
    applied = {k: list(m.effort) for k, m in msgs.items()}
    held = [applied[k] for k in (61, 62, 101, 102, 103)]  # force at t_k after the step from k-1
    for f in held:
        assert f == pytest.approx([F_CMD] * 4, abs=1e-9), held
    # from the 4th NaN (step 103) the dampers are fail-safe: the ideal actuators give the
    # passive curve's force at their relative velocity instead of F_CMD
    hw = Hardware([truck_params(load_vehicle())], "active_ideal")
    curve = hw.passive_force(np.array([msgs[139].velocity]))[0]
    assert applied[139] == pytest.approx(list(curve), abs=1e-9)
    assert all(abs(applied[139][i] - F_CMD) > 50 for i in range(4)), applied[139]
    # valid commands again: back under command
    assert applied[179] == pytest.approx([F_CMD] * 4, abs=1e-9)


def test_lockstep_timeout_and_starvation_failsafe(nodes, peer):
    def stop_at_50(k, state):
        return None if k >= 50 else joint_state(names.CORNERS, k * DT_NS, effort=[0.0] * 4)

    p, proc = run_lockstep(nodes, peer, {"step_timeout": 0.3}, command=stop_at_50, road_until=55)
    assert wait_for(lambda: int(p.diagnostics().get("timeouts", 0)) >= 3
                    and int(p.diagnostics().get("road_starvation", 0)) >= 1, 30)
    d = p.diagnostics()
    # (a loaded machine may add a timeout before step 50: then more than one fail-safe episode)
    assert d["failsafe"] == "True" and int(d["failsafe_count"]) >= 1, d
    assert "within step_timeout" in d["_message"], d
    k_now = len(p.states)
    assert wait_for(lambda: len(p.states) > k_now + 2, 10)  # still stepping, one per timeout
    assert nodes.stop(proc, signal.SIGINT) == 0


def test_realtime_stale_command_failsafe_and_sigterm(nodes, peer):
    answering = {"on": True}

    def echo(k, state):
        if not answering["on"]:
            return None
        return joint_state(names.CORNERS, to_ns(state.header.stamp), effort=[0.0] * 4)

    p = peer(command=echo)
    # stale_after generous: on a loaded machine the plant may not keep its 400 Hz
    proc = nodes.start("plant_node", params={"mode": "realtime", "hardware_front": "active",
                                             "stale_after": 0.3})

    # realtime road source: newest sample on every state (the rig's 400 Hz timer stands in)
    def road_on_state(_msg):
        z, zdot = road_sample(0)
        p.posts_pub.publish(joint_state(names.POST_NAMES, 0, z, zdot))
        p.steer_pub.publish(joint_state(names.STEERING_NAMES, 0, [0.0]))

    p.tn.node.create_subscription(JointState, names.STATE, road_on_state, qos.STREAM)
    p.start_road()
    assert wait_for(lambda: len(p.states) > 100, 20)
    assert wait_for(lambda: p.diagnostics().get("failsafe") == "False", 5)
    stale_before = int(p.diagnostics()["stale_commands"])
    answering["on"] = False
    assert wait_for(lambda: p.diagnostics().get("failsafe") == "True", 10)
    d = p.diagnostics()
    assert int(d["stale_commands"]) > stale_before and "older than stale_after" in d["_message"], d
    assert nodes.stop(proc, signal.SIGTERM) == 0


def test_recorder_back_pressure(nodes, peer):
    """Also: step 0 waits for every subscription of the step's topics to match; one the
    plant's writer cannot match (transient local against volatile) holds it until it goes."""
    p = peer(command=skyhook)
    progress = p.tn.node.create_publisher(Clock, names.RECORDER_PROGRESS, qos.EVENTS)
    unmatched = TestNode("unmatched_subscriber")
    unmatched.collect(JointState, names.DAMPER_APPLIED, qos.STREAM_HISTORY)
    proc = nodes.start("plant_node", params={"hardware_front": "active", "wait_for_recorder": True,
                                             "recorder_max_lead": 10, "duration": 0.2})
    p.start_road()
    try:
        assert wait_for(lambda: f"1 subscriber(s) of {names.DAMPER_APPLIED} to match"
                        in nodes.output(proc), 60), nodes.output(proc)[-2000:]
        assert not p.states
    finally:
        unmatched.close()
    assert wait_for(lambda: len(p.states) == 10, 30)  # steps 0..9: at most 10 ahead of "none"
    assert not wait_for(lambda: len(p.states) > 10, 1.0)
    # progress names published steps only (a later one is refused, see tests/reliability)
    for stored in (9, 19, 29, 39, 49, 59, 69):  # the recorder has stored step `stored`
        progress.publish(Clock(clock=from_ns(stored * DT_NS)))
        n = min(stored + 10, 80) + 1  # steps 0 ... stored + max_lead
        assert wait_for(lambda n=n: len(p.states) == n, 10), (stored, len(p.states))
        assert stored == 69 or not wait_for(lambda n=n: len(p.states) > n, 0.3)
    progress.publish(Clock(clock=from_ns(80 * DT_NS)))  # the last step (80) stored: finish
    assert proc.wait(30) == 0, nodes.output(proc)
    assert [s[0] for s in p.states] == [k * DT_NS for k in range(81)]


def test_step_0_waits_for_every_state_subscriber(nodes, peer):
    """With state_subscribers:=2 the plant does not start until a second subscriber matches,
    and then that late subscriber still gets state 0."""
    p = peer(command=skyhook)
    proc = nodes.start("plant_node", params={"hardware_front": "active", "duration": 0.05,
                                             "state_subscribers": 2})
    p.start_road()
    assert not wait_for(lambda: p.states, 2.0), "started with one state subscriber of two"
    late = TestNode("late_state_subscriber")
    try:
        late.collect(JointState, names.STATE, qos.STREAM)
        assert proc.wait(30) == 0, nodes.output(proc)
        assert wait_for(lambda: len(late.messages(names.STATE)) == 21, 5)
        assert to_ns(late.messages(names.STATE)[0].header.stamp) == 0
    finally:
        late.close()


def test_volatile_road_publisher_is_named_at_start_up(nodes):
    """A road source offering volatile durability cannot match the plant's transient-local road
    subscriptions (which get the look-ahead burst even when they match late): the start-up
    wait and the timeout name it."""
    road = TestNode("volatile_road")
    try:
        road.node.create_publisher(JointState, names.ROAD_POSTS, qos.STREAM)
        proc = nodes.start("plant_node", params={"startup_timeout": 3.0})
        assert proc.wait(60) == 2
        out = nodes.output(proc)
        assert "volatile_road publishes /road/posts volatile" in out, out[-2000:]
        assert "start-up timeout" in out
    finally:
        road.close()
