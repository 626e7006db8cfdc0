"""Controller nodes as real processes: answers, stamps, presets, live parameters, bad input."""

import math
import subprocess

import numpy as np
import pytest
from conftest import BIN, wait_for
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rosutil import TestNode
from sensor_msgs.msg import JointState

from cab_controller.laws import make_law
from cabrig_common import msgs, names, qos

RNG = np.random.default_rng(3)


@pytest.fixture
def ros(ros_domain):
    node = TestNode("controller_test")
    yield node
    node.close()


def states(n: int, first_step: int = 100):
    """n valid suspension states (stamps k * DT_NS) with random velocities, m/s."""
    vel = RNG.normal(0, 0.15, (n, 8))
    return [(first_step + i) * names.DT_NS for i in range(n)], vel


def publish_states(ros, pub, stamps, vel):
    for stamp, v in zip(stamps, vel, strict=True):
        pub.publish(msgs.joint_state(names.STATE_NAMES, stamp, position=np.zeros(8), velocity=v))


def wait_matched(ros, pub, topics, timeout=60.0):
    """Until every controller answers on `topics` (collected). The publisher's side of a match
    completes before the controller's, and a state sent in between is lost, so probe states (at
    rest, stamps 0, 1, 2 ... steps, below the tests' own) go out until each topic has answered;
    a last probe, answered after every earlier one, then marks where the answers are dropped."""
    ok = wait_for(lambda: pub.get_subscription_count() >= len(topics)
                  and all(ros.node.count_publishers(t) > 0 for t in topics), timeout)
    assert ok, f"controllers not up: subs {pub.get_subscription_count()}, topics {topics}"
    probes = iter(range(90))

    def probe() -> int:
        stamp = next(probes) * names.DT_NS
        publish_states(ros, pub, [stamp], [np.zeros(8)])
        return stamp

    def answered() -> bool:
        probe()
        return wait_for(lambda: all(ros.messages(t) for t in topics), 0.5)

    assert wait_for(answered, timeout), f"controllers never answered a probe state: {topics}"
    last = probe()
    assert wait_for(lambda: all(msgs.to_ns(ros.messages(t)[-1].header.stamp) == last
                                for t in topics), timeout)
    for t in topics:
        ros.clear(t)


def set_params(ros, node_name: str, **values):
    client = ros.node.create_client(SetParameters, f"/{node_name}/set_parameters")
    assert client.wait_for_service(timeout_sec=30.0)
    req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                            for k, v in values.items()])
    future = client.call_async(req)
    assert wait_for(future.done, 30.0)
    ros.node.destroy_client(client)
    return future.result().results


def test_controllers_answer_each_state_like_the_offline_law(nodes, ros):
    started = {  # node name -> (executable, preset)
        "passive": ("passive_controller", "passive"),
        "skyhook_semi_c5": ("skyhook_controller", "skyhook_semi_c5"),
        "modal_semi_h10_r10_p5": ("modal_skyhook_controller", "modal_semi_h10_r10_p5"),
        "my_lqr": ("lqr_controller", "lqr_q10"),  # renamed: publishes under its own name
    }
    for name, (exe, preset) in started.items():
        nodes.start(exe, params={"preset": preset}, name=name if name != preset else None)
    topics = [names.controller_command_topic(n) for n in started]
    for t in topics:
        ros.collect(JointState, t, qos.STREAM)
    pub = ros.node.create_publisher(JointState, names.STATE, qos.STREAM)
    wait_matched(ros, pub, topics)
    stamps, vel = states(40)
    publish_states(ros, pub, stamps, vel)
    assert wait_for(lambda: all(len(ros.messages(t)) >= 40 for t in topics), 60.0)
    for (name, (_, preset)), topic in zip(started.items(), topics, strict=True):
        law = make_law(preset)
        got = ros.messages(topic)
        assert len(got) == 40, name  # one command per state
        for msg, stamp, v in zip(got, stamps, vel, strict=True):
            assert msgs.to_ns(msg.header.stamp) == stamp
            assert list(msg.name) == list(names.CORNERS)
            assert np.array(msg.effort) == pytest.approx(law.command(v[:4], v[4:]), rel=1e-9,
                                                         abs=1e-9), name
    # A new run (stamps start again at 0): the LQR's filter state starts afresh.
    lqr_topic = names.controller_command_topic("my_lqr")
    stamps2, vel2 = states(5, first_step=0)
    publish_states(ros, pub, stamps2, vel2)
    assert wait_for(lambda: len(ros.messages(lqr_topic)) >= 45, 60.0)
    fresh = make_law("lqr_q10")
    for msg, stamp, v in zip(ros.messages(lqr_topic)[40:], stamps2, vel2, strict=True):
        assert msgs.to_ns(msg.header.stamp) == stamp
        assert np.array(msg.effort) == pytest.approx(fresh.command(v[:4], v[4:]), rel=1e-9,
                                                     abs=1e-9)


def test_laws_beyond_the_thesis_get_the_strokes_from_the_positions(nodes, ros):
    started = {"tuned_active": "lqg_controller", "tuned_semi": "lqg_controller",
               "hybrid_semi": "hybrid_controller"}
    for preset, exe in started.items():
        nodes.start(exe, params={"preset": preset})
    topics = [names.controller_command_topic(n) for n in started]
    for t in topics:
        ros.collect(JointState, t, qos.STREAM)
    pub = ros.node.create_publisher(JointState, names.STATE, qos.STREAM)
    wait_matched(ros, pub, topics)
    for preset in started:  # the probes went through the laws too: reset with a new run
        ros.clear(names.controller_command_topic(preset))
    stamps, vel = states(30, first_step=0)
    pos = RNG.normal(0, 0.02, (30, 8))
    for stamp, v, p in zip(stamps, vel, pos, strict=True):
        pub.publish(msgs.joint_state(names.STATE_NAMES, stamp, position=p, velocity=v))
    assert wait_for(lambda: all(len(ros.messages(t)) >= 30 for t in topics), 60.0)
    for preset, topic in zip(started, topics, strict=True):
        law = make_law(preset)
        for msg, v, p in zip(ros.messages(topic), vel, pos, strict=True):
            want = law.control(v[:4], v[4:], p[:4] - p[4:])
            assert np.array(msg.effort) == pytest.approx(want, rel=1e-9, abs=1e-9), preset


def test_live_gain_change_accepted_or_refused(nodes, ros):
    nodes.start("skyhook_controller", params={"preset": "skyhook_active_c20"})
    topic = names.controller_command_topic("skyhook_active_c20")
    ros.collect(JointState, topic, qos.STREAM)
    pub = ros.node.create_publisher(JointState, names.STATE, qos.STREAM)
    wait_matched(ros, pub, [topic])

    def answer(step):
        n = len(ros.messages(topic))
        publish_states(ros, pub, [step * names.DT_NS], [np.array([0.1] * 4 + [0.0] * 4)])
        assert wait_for(lambda: len(ros.messages(topic)) > n, 30.0)
        return ros.messages(topic)[-1].effort[0]

    assert answer(100) == pytest.approx(-2000.0)  # c_sky 20 kN s/m, v_upper 0.1 m/s
    for bad in ({"c_sky": -5.0}, {"c_sky": math.nan}, {"preset": "skyhook_semi_c1"}):
        (result,) = set_params(ros, "skyhook_active_c20", **bad)
        assert not result.successful and result.reason, bad
    assert answer(101) == pytest.approx(-2000.0)  # old value kept (steps above the probes)
    (result,) = set_params(ros, "skyhook_active_c20", c_sky=35000.0)
    assert result.successful, result.reason
    assert answer(102) == pytest.approx(-3500.0)


def test_invalid_states_are_skipped_and_counted(nodes, ros):
    nodes.start("modal_skyhook_controller", params={"preset": "modal_active_h100_r50_p50"})
    topic = names.controller_command_topic("modal_active_h100_r50_p50")
    ros.collect(JointState, topic, qos.STREAM)
    ros.collect(DiagnosticArray, names.DIAGNOSTICS, qos.EVENTS)
    pub = ros.node.create_publisher(JointState, names.STATE, qos.STREAM)
    wait_matched(ros, pub, [topic])
    nan = np.zeros(8)
    nan[3] = math.nan
    pub.publish(msgs.joint_state(names.STATE_NAMES, 1 * names.DT_NS, velocity=nan))
    wrong = msgs.joint_state([f"x{i}" for i in range(8)], 2 * names.DT_NS, velocity=np.zeros(8))
    pub.publish(wrong)
    short = msgs.joint_state(names.STATE_NAMES, 3 * names.DT_NS, velocity=np.zeros(7))
    pub.publish(short)
    publish_states(ros, pub, [4 * names.DT_NS], [np.full(8, 0.01)])
    assert wait_for(lambda: len(ros.messages(topic)) >= 1, 30.0)

    def rejected(level):
        for arr in ros.messages(names.DIAGNOSTICS):
            for st in arr.status:
                vals = {kv.key: kv.value for kv in st.values}
                if (st.name == "modal_active_h100_r50_p50" and st.level == level
                        and vals.get("rejected_states") == "3"):
                    return True
        return False

    assert wait_for(lambda: rejected(DiagnosticStatus.WARN), 30.0)  # at once and every second
    assert wait_for(lambda: rejected(DiagnosticStatus.OK), 30.0)  # answering again: back to OK
    got = ros.messages(topic)
    assert [msgs.to_ns(m.header.stamp) for m in got] == [4 * names.DT_NS]  # only the valid one
    assert all(math.isfinite(f) for f in got[0].effort)


def test_invalid_preset_or_start_gain_exits_2_with_the_reason(ros_domain):
    cases = [  # (arguments, text the error must contain); started at once to save time
        (["skyhook_controller", "-p", "preset:=lqr_q1"], "preset 'lqr_q1'; valid: skyhook_active"),
        (["lqr_controller", "-p", "preset:=lqr_q5"], "preset 'lqr_q5'; valid: lqr_q1, lqr_q10"),
        (["skyhook_controller", "-p", "preset:=skyhook_semi_c5", "-p", "v0:=-0.01"], "v0"),
    ]
    procs = [subprocess.Popen([str(BIN / exe), "--ros-args", *args], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for (exe, *args), _ in cases]
    for proc, (args, text) in zip(procs, cases, strict=True):
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 2, (args, err)
        assert "error: " in err and text in err, (args, err)


def test_help():
    out = subprocess.run([str(BIN / "modal_skyhook_controller"), "--help"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0 and "modal_semi_h10_r5_p10" in out.stdout and "c_roll" in out.stdout
