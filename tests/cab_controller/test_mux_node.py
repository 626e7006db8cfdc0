"""damper_mux and controller_select as processes, over real topics, in lockstep.

The test plays the plant (states stamped k * DT_NS, /clock) and, where it says so, the
controllers (publishers on /cab/controllers/<name>/command); the last test uses the real
passive_controller and skyhook_controller processes.
"""

import math
import signal
import time

import pytest
from conftest import wait_for
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock
from rosutil import TestNode
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from cab_controller.mux import blend_weight
from cabrig_common import msgs, names, qos
from cabrig_common.names import DT_NS

A = [100.0, 200.0, 300.0, 400.0]
B = [-1000.0, 0.0, 1000.0, 2000.0]
P = [10.0, 20.0, 30.0, 40.0]
FAKE = ("passive", "ctl_a", "ctl_b")


class Rig:
    """The test side: plant (state, clock), optional fake controllers, observers."""

    def __init__(self, controllers=FAKE, fake=FAKE):
        self.t = TestNode("mux_test")
        n = self.t.node
        self.state_pub = n.create_publisher(JointState, names.STATE, qos.STREAM)
        self.clock_pub = n.create_publisher(Clock, names.CLOCK, qos.STREAM)
        self.select_pub = n.create_publisher(String, names.CONTROLLER_SELECT, qos.EVENTS)
        self.cmd_pubs = {c: n.create_publisher(JointState, names.controller_command_topic(c),
                                               qos.STREAM) for c in fake}
        self.real_subs = []  # the test's own subscriptions to real controllers' commands
        self.t.collect(JointState, names.DAMPER_COMMAND, qos.STREAM)
        self.t.collect(String, names.CONTROLLER_ACTIVE, qos.LATCHED)
        self.t.collect(DiagnosticArray, names.DIAGNOSTICS, qos.EVENTS)
        for c in controllers:
            if c not in fake:
                self.real_subs.append(self.t.collect(
                    JointState, names.controller_command_topic(c), qos.STREAM))

    def wait_ready(self, mux_proc, nodes, active):
        def ready():
            assert mux_proc.poll() is None, nodes.output(mux_proc)
            return (self.state_pub.get_subscription_count() > 0
                    and self.select_pub.get_subscription_count() > 0
                    and self.t.node.count_publishers(names.DAMPER_COMMAND) > 0
                    and self.active() == active)
        assert wait_for(ready, 30), nodes.output(mux_proc)
        time.sleep(qos.MATCH_SETTLE_S)

    def active(self):
        got = self.t.messages(names.CONTROLLER_ACTIVE)
        return got[-1].data if got else None

    def forwarded(self):
        return {msgs.to_ns(m.header.stamp): list(m.effort)
                for m in self.t.messages(names.DAMPER_COMMAND)}

    def diag_texts(self):
        return [(s.message, {kv.key: kv.value for kv in s.values})
                for m in self.t.messages(names.DIAGNOSTICS) for s in m.status
                if s.name == "damper_mux"]

    def levels(self, text):
        """Levels of the mux's diagnostics whose message contains `text`."""
        return {s.level for m in self.t.messages(names.DIAGNOSTICS) for s in m.status
                if s.name == "damper_mux" and text in s.message}

    def step_at(self, ns, **commands):
        """Publish /clock and the state stamped `ns`, then the fake controllers' commands."""
        stamp = msgs.from_ns(ns)
        self.clock_pub.publish(Clock(clock=stamp))
        self.state_pub.publish(msgs.joint_state(names.STATE_NAMES, ns, position=[0.0] * 8,
                                                velocity=[0.1, -0.1, 0.2, 0.05, 0, 0, 0, 0]))
        for c, effort in commands.items():
            m = JointState(name=list(names.CORNERS), effort=effort)
            m.header.stamp = stamp
            self.cmd_pubs[c].publish(m)

    def step(self, k, wait=True, timeout=10.0, **commands):
        """Lockstep step k: publish (step_at k * DT_NS) and wait for the mux's command stamped
        t_k; returns it."""
        self.step_at(k * DT_NS, **commands)
        if wait:
            assert wait_for(lambda: k * DT_NS in self.forwarded(), timeout), f"no command for {k}"
            return self.forwarded()[k * DT_NS]
        return None

    def select(self, name):
        self.select_pub.publish(String(data=name))

    def close(self):
        self.t.close()


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def start_mux(nodes, controllers=FAKE, **params):
    p = {"controllers": "[" + ", ".join(controllers) + "]", "use_sim_time": True}
    p.update(params)
    return nodes.start("damper_mux", params=p)


def test_forward_switch_crossfade_latched_and_refusals(nodes, rig):
    # ctl_dead never runs: the mux offers its command after startup_wait anyway
    mux = start_mux(nodes, controllers=(*FAKE, "ctl_dead"), initial="ctl_a",
                    crossfade_time=0.025, crossfade_shape="linear", startup_wait=2.0)
    rig.wait_ready(mux, nodes, "ctl_a")
    for k in range(3):
        assert rig.step(k, passive=P, ctl_a=A, ctl_b=B) == A
    assert sorted(rig.forwarded()) == [0, DT_NS, 2 * DT_NS]  # the state's stamp, once each

    # refused: unknown, and known but not running (no publisher): nothing changes
    rig.select("ctl_nope")
    rig.select("ctl_dead")
    assert wait_for(lambda: {v.get("refused") for _, v in rig.diag_texts()} >=
                    {"ctl_nope", "ctl_dead"}, 10), rig.diag_texts()
    assert rig.step(3, passive=P, ctl_a=A, ctl_b=B) == A
    assert rig.active() == "ctl_a"
    assert rig.levels("refused") == {DiagnosticStatus.WARN}

    # a live switch: accepted, takes effect on the next state, fades over 10 steps
    rig.select("ctl_b")
    assert wait_for(lambda: any("switch to ctl_b accepted" in m for m, _ in rig.diag_texts()), 10)
    faded = [rig.step(k, passive=P, ctl_a=A, ctl_b=B) for k in range(4, 16)]
    for i, got in enumerate(faded[:10]):
        w = blend_weight((i + 1) / 10, "linear")
        assert got == pytest.approx([a + w * (b - a) for a, b in zip(A, B, strict=True)])
    assert faded[9] == faded[10] == B
    assert wait_for(lambda: rig.active() == "ctl_b", 5)

    late = TestNode("late_joiner")  # the active topic is latched
    try:
        late.collect(String, names.CONTROLLER_ACTIVE, qos.LATCHED)
        assert wait_for(lambda: [m.data for m in late.messages(names.CONTROLLER_ACTIVE)] ==
                        ["ctl_b"], 10)
    finally:
        late.close()


def test_invalid_commands_fall_back_never_nan(nodes, rig):
    mux = start_mux(nodes, initial="ctl_a", crossfade_time=0.0)
    rig.wait_ready(mux, nodes, "ctl_a")
    assert rig.step(0, passive=P, ctl_a=A) == A
    assert rig.step(1, passive=P, ctl_a=[math.nan, 1.0, 2.0, 3.0]) == P  # same step, fallback
    assert wait_for(lambda: rig.active() == "passive", 5)
    for k in range(2, 5):
        assert rig.step(k, passive=P, ctl_a=[math.inf] * 4) == P
    assert all(math.isfinite(x) for e in rig.forwarded().values() for x in e)
    assert wait_for(lambda: any("ctl_a sent an invalid command" in m and "falling back" in m
                                for m, _ in rig.diag_texts()), 5), rig.diag_texts()
    assert rig.levels("falling back") == {DiagnosticStatus.ERROR}
    # the fallback sending the wrong names is reported too, and not forwarded
    rig.step(5, wait=False, passive=[1.0, 2.0, 3.0])
    assert wait_for(lambda: any("invalid command" in m and "passive" in m
                                for m, _ in rig.diag_texts()), 5)
    assert 5 * DT_NS not in rig.forwarded()


def test_silent_active_times_out_to_the_live_set_fallback(nodes, rig):
    mux = start_mux(nodes, initial="ctl_a", crossfade_time=0.0, command_timeout=0.2)
    rig.wait_ready(mux, nodes, "ctl_a")
    client = AsyncParameterClient(rig.t.node, "damper_mux")
    assert client.wait_for_services(timeout_sec=20)

    def set_fallback(name):
        fut = client.set_parameters([Parameter("fallback", value=name)])
        assert wait_for(fut.done, 10)
        return fut.result().results[0]

    refused = set_fallback("ctl_nope")  # validated live: not among the controllers
    assert not refused.successful and "ctl_nope" in refused.reason
    assert set_fallback("ctl_b").successful
    assert rig.step(0, passive=P, ctl_a=A, ctl_b=B) == A
    t0 = time.monotonic()
    assert rig.step(1, passive=P, ctl_b=B) == B  # ctl_a silent: the new fallback, same step
    assert time.monotonic() - t0 >= 0.2
    assert wait_for(lambda: rig.active() == "ctl_b", 5)
    assert any("did not answer" in m and "falling back to ctl_b" in m
               for m, _ in rig.diag_texts())


def test_controller_select_schedule_in_sim_time(nodes, rig):
    mux = start_mux(nodes, initial="passive", crossfade_time=0.0)
    rig.wait_ready(mux, nodes, "passive")
    sel = nodes.start("controller_select", params={
        "use_sim_time": True, "schedule": "['0.02:ctl_a', '0.04:ctl_b']"})
    # the select tool is up when its request is at the mux
    assert wait_for(lambda: any("ctl_a accepted, at t = 0.02" in m
                                for m, _ in rig.diag_texts()), 30), nodes.output(sel)
    got = [rig.step(k, passive=P, ctl_a=A, ctl_b=B) for k in range(0, 16)]
    # deterministic: switched on the first steps stamped >= 0.02 s (k = 8) and 0.04 s (k = 16)
    assert got == [P] * 8 + [A] * 8
    assert wait_for(lambda: any("ctl_b accepted, at t = 0.04" in m
                                for m, _ in rig.diag_texts()), 10), nodes.output(sel)
    got = [rig.step(k, passive=P, ctl_a=A, ctl_b=B) for k in range(16, 20)]
    assert got == [B] * 4
    assert sel.wait(15) == 0, nodes.output(sel)
    assert "active: ctl_b" in nodes.output(sel)

    refused = nodes.start("controller_select", params={"name": "ctl_nope"})
    assert refused.wait(30) == 1, nodes.output(refused)
    assert "refused" in nodes.output(refused)
    assert rig.active() == "ctl_b"


def test_killing_the_real_active_controller_falls_back(nodes):
    sky = "skyhook_active_c20"
    rig = Rig(controllers=("passive", sky), fake=())
    try:
        passive = nodes.start("passive_controller", params={"use_sim_time": True})
        active = nodes.start("skyhook_controller", params={"use_sim_time": True, "preset": sky})
        mux = start_mux(nodes, controllers=("passive", sky), initial=sky,
                        command_timeout=2.0)  # a loaded machine must not fall back early
        rig.wait_ready(mux, nodes, sky)
        assert wait_for(lambda: rig.state_pub.get_subscription_count() >= 3, 30)
        # the test hears the controllers itself: matched before the first state
        assert wait_for(lambda: all(s.get_publisher_count() > 0 for s in rig.real_subs), 30)
        sky_topic = names.controller_command_topic(sky)

        def sent():
            return {msgs.to_ns(m.header.stamp): list(m.effort)
                    for m in rig.t.messages(sky_topic)}

        for k in range(5):
            got = rig.step(k, timeout=30 if k == 0 else 10)  # the first answer: a cold process
            # the test's copy is a delivery of its own, which may come after the mux's output
            assert wait_for(lambda ns=k * DT_NS: ns in sent(), 10), f"the test never heard step {k}"
            assert got == sent()[k * DT_NS]  # the skyhook's own command, same stamp
        assert any(abs(x) > 1.0 for x in got)
        nodes.stop(active, sig=signal.SIGKILL)
        for k in range(5, 30):
            assert all(math.isfinite(x) for x in rig.step(k, timeout=10))
        assert rig.active() == "passive"
        passive_topic = names.controller_command_topic("passive")

        def passive_cmds():
            return {msgs.to_ns(m.header.stamp): list(m.effort)
                    for m in rig.t.messages(passive_topic)}

        assert wait_for(lambda: 29 * DT_NS in passive_cmds(), 10)
        assert rig.forwarded()[29 * DT_NS] == pytest.approx(passive_cmds()[29 * DT_NS])
        assert wait_for(lambda: any(f"controller {sky} did not answer" in m and "passive" in m
                                    for m, _ in rig.diag_texts()), 5), rig.diag_texts()
        assert passive.poll() is None
    finally:
        rig.close()


def test_realtime_forwards_and_watchdog_falls_back(nodes, rig):
    mux = start_mux(nodes, initial="ctl_a", crossfade_time=0.0, mode="realtime",
                    use_sim_time=False, stale_after=0.1)
    rig.wait_ready(mux, nodes, "ctl_a")
    sent = []

    def run(seconds, **commands):  # a ~400 Hz plant on wall time, stamped with the wall time
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            sent.append(time.time_ns())
            rig.step_at(sent[-1], **commands)
            time.sleep(DT_NS * 1e-9)

    run(0.5, passive=P, ctl_a=A)
    assert wait_for(lambda: len(rig.forwarded()) > 20, 5)
    assert all(e == A for e in rig.forwarded().values())
    assert set(rig.forwarded()) <= set(sent)  # the states' stamps
    run(0.5, passive=P)  # ctl_a falls silent: the watchdog gives the dampers the fallback
    assert wait_for(lambda: rig.active() == "passive", 5)
    last = max(rig.forwarded())
    assert rig.forwarded()[last] == P
    assert any("ctl_a sent no command" in m for m, _ in rig.diag_texts())


def test_raw_stamp_matches_the_deserialised_header():
    from rclpy.serialization import serialize_message

    from cab_controller.mux_node import raw_stamp_ns

    for ns in (0, DT_NS, 1_797_184_029_371_798_210, 7 * DT_NS + 1):
        m = msgs.joint_state(names.STATE_NAMES, ns, [0.0] * 8, [0.0] * 8)
        assert raw_stamp_ns(serialize_message(m)) == ns
