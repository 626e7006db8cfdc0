"""comfort_monitor_node as a process, fed over real topics: values consistent with offline."""

import time

import numpy as np
import pytest
from conftest import wait_for
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosutil import TestNode
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64

from cabrig_common import names, qos
from cabrig_common.msgs import from_ns, to_ns
from comfort_eval import iso2631
from comfort_eval.metrics_live import LiveComfort

FS = 400.0
SECONDS = 6.0


def _signal():
    n = int(SECONDS * FS)
    t = np.arange(n) / FS
    rng = np.random.default_rng(11)
    acc = np.stack([0.2 * np.sin(2 * np.pi * 1.6 * t), 0.3 * rng.normal(size=n),
                    0.5 * np.sin(2 * np.pi * 5 * t) + 0.1 * rng.normal(size=n)], axis=1)
    acc[0] = 0.0
    acc[:, 2] += 9.81
    return np.arange(n, dtype=np.int64) * names.DT_NS, acc


def _offline(stamps, acc, upto_ns, window_s=None):
    """Weighted r.m.s. per axis of the samples up to `upto_ns` (offline, exact weighting)."""
    keep = stamps <= upto_ns
    if window_s is not None:
        keep &= stamps > upto_ns - window_s * 1e9
    out = {}
    for i, a in enumerate("xyz"):
        w = iso2631.weight(acc[:, i] - acc[0, i], FS, iso2631.AXIS_WEIGHTING[a])
        out[a] = float(np.sqrt(np.mean(w[keep] ** 2)))
    return out


def test_live_core_matches_offline():
    stamps, acc = _signal()
    live = LiveComfort(FS, window_s=2.0)
    for t, a in zip(stamps, acc, strict=True):
        live.push(int(t), a)
    live.flush()
    v = live.values()
    assert v["stamp_ns"] == stamps[-1 - live.delay]
    want = _offline(stamps, acc, v["stamp_ns"])
    want_win = _offline(stamps, acc, v["stamp_ns"], 2.0)
    for a in "xyz":
        assert v["aw"][a] == pytest.approx(want[a], rel=2e-3)
        assert v["aw_window"][a] == pytest.approx(want_win[a], rel=2e-3)
    assert v["av"] == pytest.approx(iso2631.combined(want), rel=2e-3)


def test_monitor_node_over_topics(nodes):
    stamps, acc = _signal()
    probe = TestNode("comfort_monitor_probe")
    try:
        # reliable and as deep as the whole test signal: the writer keeps every sample until
        # the monitor (2000 deep) has it, however loaded the machine is
        deep = QoSProfile(depth=len(stamps), reliability=ReliabilityPolicy.RELIABLE)
        pub = probe.node.create_publisher(Imu, names.IMU_B_PILLAR, deep)
        probe.collect(Vector3Stamped, "/cab/comfort/aw", qos.EVENTS)
        probe.collect(Vector3Stamped, "/cab/comfort/aw_window", qos.EVENTS)
        probe.collect(Float64, "/cab/comfort/av", qos.EVENTS)
        probe.collect(DiagnosticArray, names.DIAGNOSTICS, qos.EVENTS)
        proc = nodes.start("comfort_monitor_node", params={"window_s": 3.0})
        assert wait_for(lambda: pub.get_subscription_count() > 0
                        and probe.node.count_publishers("/cab/comfort/aw") > 0, 60), \
            nodes.output(proc)
        time.sleep(qos.MATCH_SETTLE_S)
        for k, (t, a) in enumerate(zip(stamps, acc, strict=True)):
            msg = Imu()
            msg.header.stamp = from_ns(int(t))
            msg.header.frame_id = "b_pillar"
            msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = (
                float(a[0]), float(a[1]), float(a[2]))
            msg.orientation.w = 1.0
            pub.publish(msg)
            if k % 50 == 49:
                time.sleep(0.03)
        # one publication per second of IMU time after the first: at 1, 2, ... 5 s
        assert wait_for(lambda: len(probe.messages("/cab/comfort/aw")) >= 5, 30), \
            nodes.output(proc)
        assert wait_for(lambda: len(probe.messages("/cab/comfort/av")) >= 5, 5)
        aws = probe.messages("/cab/comfort/aw")
        wins = probe.messages("/cab/comfort/aw_window")
        avs = probe.messages("/cab/comfort/av")
        assert proc.poll() is None, nodes.output(proc)
    finally:
        probe.close()
    assert len(aws) == 5
    for msg, win, av in zip(aws, wins, avs, strict=True):
        upto = to_ns(msg.header.stamp)
        want = _offline(stamps, acc, upto)
        want_win = _offline(stamps, acc, upto, 3.0)
        got = {"x": msg.vector.x, "y": msg.vector.y, "z": msg.vector.z}
        got_win = {"x": win.vector.x, "y": win.vector.y, "z": win.vector.z}
        for a in "xyz":
            assert got[a] == pytest.approx(want[a], rel=5e-3), (upto, a)
            assert got_win[a] == pytest.approx(want_win[a], rel=5e-3), (upto, a)
        assert av.data == pytest.approx(iso2631.combined(want), rel=5e-3)
    assert to_ns(aws[-1].header.stamp) == 5 * 10**9 - 64 * names.DT_NS
    statuses = [s for d in probe.messages(names.DIAGNOSTICS) for s in d.status
                if s.name == "comfort_monitor"]
    assert any("av " in s.message for s in statuses)
    gaps = [kv.value for s in statuses for kv in s.values if kv.key == "gaps"]
    assert not gaps, f"samples lost in transit: {gaps}"


def test_monitor_help():
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).parent / "comfort_monitor_node"
    out = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "/cab/comfort/aw" in out.stdout
