"""plant_with_recorder and plant_with_mux (cabrig_study.compose): the plant with the bag
recorder, or with the damper mux and its hosted controllers, in one process.

What plant_with_recorder records, against the recorder as a process of its own, is
test_hosted_controllers'; its SIGKILL is test_kill's; plant_with_mux's threads under SCHED_FIFO
are test_rt_priority's; here: --help, refused configurations, a stop signal, and the composed
realtime loop through rig.sh (the forwarded command is the hosted law's answer to the state of
its stamp, and the plant reports the latency it saw)."""

import signal
import subprocess
import time

import numpy as np
import pytest
from conftest import REPO, reaped, wait_for
from rosutil import TestNode
from sensor_msgs.msg import JointState

from cabrig_common import msgs, names, qos
from cabrig_common.cdr import parse_joint_state
from cabrig_common.names import DT_NS
from comfort_eval.bag import BagReader

pytestmark = pytest.mark.graph


def test_help_names_both_nodes(nodes):
    p = nodes.start("plant_with_recorder", "--help")
    assert p.wait(30) == 0
    out = nodes.output(p)
    assert "plant_node: the truck" in out and "bag_recorder_node: record" in out


def test_help_of_the_plant_with_the_mux(nodes):
    p = nodes.start("plant_with_mux", "--help")
    assert p.wait(30) == 0
    out = nodes.output(p)
    assert "plant_node: the truck" in out and "damper_mux: forwards" in out


@pytest.mark.parametrize(("param", "value", "says"), [
    ("hardware_front", "rocket", "error: invalid parameter"),   # the plant's
    ("controllers", "[passive, passive]", "names repeat"),      # the mux's
    ("hosted", "[rocket]", "not controller presets")])
def test_a_refused_parameter_of_either_node_is_an_error(nodes, param, value, says):
    p = nodes.start("plant_with_mux", params={"mode": "realtime", param: value})
    assert p.wait(60) == 2, nodes.output(p)
    assert says in nodes.output(p)


def test_a_refused_plant_parameter_leaves_no_bag(nodes, tmp_path):
    bag = tmp_path / "bag"
    p = nodes.start("plant_with_recorder", params={"hardware_front": "rocket", "bag": str(bag)})
    assert p.wait(60) == 2, nodes.output(p)
    assert "error: invalid parameter" in nodes.output(p) and not bag.exists()


def test_a_refused_bag_directory_is_an_error(nodes, tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "other.txt").write_text("not a bag")
    p = nodes.start("plant_with_recorder", params={"bag": str(bag)})
    assert p.wait(60) == 2, nodes.output(p)
    assert f"error: bag {str(bag)!r}" in nodes.output(p)
    assert [f.name for f in bag.iterdir()] == ["other.txt"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_stores_what_is_in_flight_and_closes_the_bag(nodes, tmp_path, sig):
    """A burst of damper commands, then at once the signal: exit 0, the bag closed and holding
    every command of the burst (the recorder drains after the plant has stopped)."""
    bag = tmp_path / "bag"
    p = nodes.start("plant_with_recorder", params={
        "use_sim_time": True, "wait_for_recorder": True, "bag": str(bag)})
    t = TestNode("compose_test")
    try:
        pub = t.node.create_publisher(JointState, names.DAMPER_COMMAND, qos.STREAM)
        assert wait_for(lambda: pub.get_subscription_count() >= 2  # the plant, the recorder
                        and "model kernels ready" in nodes.output(p), 90), nodes.output(p)
        time.sleep(qos.MATCH_SETTLE_S)
        burst = 150
        for k in range(burst):
            pub.publish(msgs.joint_state(names.CORNERS, k * DT_NS,
                                         effort=[float(k)] * 4))
        p.send_signal(sig)
        assert p.wait(30) == 0, nodes.output(p)
    finally:
        t.close()
    assert (bag / "metadata.yaml").is_file(), nodes.output(p)
    got = [m.effort[0] for _, _, m in BagReader(bag).messages([names.DAMPER_COMMAND])]
    assert got == [float(k) for k in range(burst)], nodes.output(p)


def test_the_realtime_loop_in_the_plants_process(ros_domain, tmp_path):
    """rig.sh --realtime (plant_with_mux): the damper command of a state is the hosted
    skyhook's -c_sky * v_upper of that very state (the mux in the plant's process forwards the
    active law's answer), nearly every state gets one, and the plant's /diagnostics count the
    commands' latency."""
    bag = tmp_path / "b"
    with reaped(subprocess.Popen(
            [str(REPO / "scripts" / "rig.sh"), "--scenario", "less", "--controller",
             "skyhook_active_c20", "--controller", "passive", "--realtime", "--duration", "3",
             "--quiet", "--bag", str(bag)],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)) as rig:
        out, _ = rig.communicate(timeout=150)
    assert rig.returncode == 0, out[-3000:]
    logs = bag / "logs"  # the mux logs in the plant's process; no process of its own
    assert "active controller: skyhook_active_c20" in (logs / "plant.log").read_text()
    assert not (logs / "damper_mux.log").exists(), sorted(p.name for p in logs.iterdir())
    reader = BagReader(bag)
    upper_v = {}
    for _, _, raw in reader.messages([names.STATE], raw=True):
        m = parse_joint_state(raw)
        upper_v[m.stamp_ns] = np.array(m.velocity[:4])
    forwarded = [parse_joint_state(raw) for _, _, raw in
                 reader.messages([names.DAMPER_COMMAND], raw=True)]
    assert len(upper_v) > 1000 and len(forwarded) > 0.9 * len(upper_v), (len(upper_v),
                                                                           len(forwarded))
    skyhook = [c for c in forwarded if c.stamp_ns in upper_v
               and np.array_equal(np.array(c.effort), -20e3 * upper_v[c.stamp_ns])]
    assert len(skyhook) > 0.9 * len(forwarded)  # the rest: a fallback to passive under load
    plant = {}
    for _, _, msg in reader.messages([names.DIAGNOSTICS]):
        for st in msg.status:
            if st.name == "plant_node":
                plant = {kv.key: kv.value for kv in st.values}
    n = int(plant["command_latency_n"])
    assert n > 0.9 * len(forwarded) - 400  # the last second's commands come after its report
    assert 0 < float(plant["command_latency_p50_ms"]) <= float(plant["command_latency_p99_ms"])
    assert float(plant["command_latency_p99_ms"]) <= float(plant["command_latency_max_ms"])
