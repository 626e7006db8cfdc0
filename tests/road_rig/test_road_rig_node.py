"""road_rig_node as a process: lockstep feeding with no gap or duplicate, realtime, refusals."""

import threading
import time

import numpy as np
import pytest
from conftest import wait_for
from rosgraph_msgs.msg import Clock as ClockMsg
from rosutil import TestNode
from sensor_msgs.msg import JointState

from cabrig_common import names, qos
from cabrig_common.msgs import from_ns, to_ns
from road_rig.scenarios import build


class PlantLikeConsumer:
    """Takes the road like plant_node does: waits for the samples of steps k and k+1, then
    publishes /clock t_k (the plant's step), and checks the look-ahead bound on the way."""

    def __init__(self, tn: TestNode):
        self.tn = tn
        self.cond = threading.Condition()
        self.posts: list[tuple[int, list, list]] = []
        self.steer: list[tuple[int, float]] = []
        self.max_seen_at_clock: list[tuple[int, int]] = []
        road = qos.STREAM_HISTORY   # as the plant subscribes
        tn.node.create_subscription(JointState, names.ROAD_POSTS, self._on_posts, road)
        tn.node.create_subscription(JointState, names.STEERING, self._on_steer, road)
        self.clock = tn.node.create_publisher(ClockMsg, names.CLOCK, qos.STREAM)

    def _on_posts(self, msg):
        with self.cond:
            self.posts.append((to_ns(msg.header.stamp), list(msg.position), list(msg.velocity),
                               list(msg.name)))
            self.cond.notify_all()

    def _on_steer(self, msg):
        with self.cond:
            self.steer.append((to_ns(msg.header.stamp), msg.position[0], list(msg.name)))
            self.cond.notify_all()

    def _have(self, k):
        ns = k * names.DT_NS
        return bool(self.posts) and self.posts[-1][0] >= ns and bool(self.steer) \
            and self.steer[-1][0] >= ns

    def run(self, steps: int, timeout: float) -> None:
        end = time.monotonic() + timeout
        for k in range(steps):
            with self.cond:
                while not self._have(k + 1):
                    left = end - time.monotonic()
                    assert left > 0, f"no road sample for step {k + 1}"
                    self.cond.wait(min(left, 0.5))
                self.max_seen_at_clock.append((k, self.posts[-1][0] // names.DT_NS))
            self.clock.publish(ClockMsg(clock=from_ns(k * names.DT_NS)))


def _wait_exit(proc, timeout):
    try:
        return proc.wait(timeout)
    except Exception:
        return None


@pytest.mark.parametrize("scenario, params, steps, recorder_first", [
    ("badly", {"seed": 5}, 2000, False),
    ("lane_change_1s", {"lookahead_steps": 10}, 600, True),
])
def test_lockstep_samples_exact_stamps_no_gap_no_duplicate_bounded_lookahead(
        nodes, scenario, params, steps, recorder_first):
    """With recorder_first, a recorder-like subscriber (no /clock) is there long before the
    plant: the rig must wait for the plant, and both must get every sample from step 0."""
    lookahead = params.get("lookahead_steps", 40)
    recorder = TestNode("recorder_like") if recorder_first else None
    tn = None
    try:
        if recorder:
            rec_sub = recorder.collect(JointState, names.ROAD_POSTS, qos.STREAM)
            recorder.collect(JointState, names.STEERING, qos.STREAM)
        nodes.start("road_rig_node", params={"scenario": scenario, "use_sim_time": True,
                                             **params})
        if recorder:
            assert wait_for(lambda: rec_sub.get_publisher_count() == 1, 60)  # matched
            time.sleep(1.5)
            assert not recorder.messages(names.ROAD_POSTS), "started before the plant came"
        tn = TestNode("plant_like")
        consumer = PlantLikeConsumer(tn)
        consumer.run(steps, timeout=60.0)
        last = (steps - 1 + lookahead) * names.DT_NS  # the look-ahead of the last clock
        wait_for(lambda: consumer.posts and consumer.posts[-1][0] >= last
                 and consumer.steer and consumer.steer[-1][0] >= last, 10)
        time.sleep(0.3)  # and nothing after it
        with consumer.cond:
            posts, steer = list(consumer.posts), list(consumer.steer)
        recorded = recorder.messages(names.ROAD_POSTS) if recorder else None
    finally:
        for node in (tn, recorder):
            if node:
                node.close()
    last_clock = steps - 1
    expected = np.arange(last_clock + lookahead + 1) * names.DT_NS
    assert [p[0] for p in posts] == expected.tolist()  # each stamp once, in order, no gap
    assert [s[0] for s in steer] == expected.tolist()
    assert posts[0][3] == list(names.POST_NAMES) and steer[0][2] == list(names.STEERING_NAMES)
    # never more than lookahead ahead of the newest /clock (before any clock: 0 ... lookahead)
    for k, seen in consumer.max_seen_at_clock:
        assert seen <= (k - 1 if k else 0) + lookahead
    # the values are the scenario's
    sc = build(scenario, seed=params.get("seed", 0))
    t = expected * 1e-9
    z, zd = sc.posts(t)
    np.testing.assert_allclose([p[1] for p in posts], z, rtol=0, atol=1e-12)
    np.testing.assert_allclose([p[2] for p in posts], zd, rtol=0, atol=1e-10)
    np.testing.assert_allclose([s[1] for s in steer], sc.steering(t), rtol=0, atol=1e-12)
    if recorded is not None:
        assert [to_ns(m.header.stamp) for m in recorded] == expected.tolist()


def test_realtime_publishes_at_400_hz(nodes):
    tn = TestNode("rt_listener")
    try:
        tn.collect(JointState, names.ROAD_POSTS, qos.STREAM)
        tn.collect(JointState, names.STEERING, qos.STREAM)
        nodes.start("road_rig_node", params={"scenario": "sweep", "mode": "realtime"})
        deadline = time.monotonic() + 30
        while len(tn.messages(names.ROAD_POSTS)) < 10 and time.monotonic() < deadline:
            time.sleep(0.05)
        n0, t0 = len(tn.messages(names.ROAD_POSTS)), time.monotonic()
        time.sleep(2.0)
        rate = (len(tn.messages(names.ROAD_POSTS)) - n0) / (time.monotonic() - t0)
        msgs = tn.messages(names.ROAD_POSTS)
    finally:
        tn.close()
    assert 150 < rate < 480  # 400 Hz nominal; tolerant under load
    stamps = [to_ns(m.header.stamp) for m in msgs]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    assert stamps[-1] > 1.5e18  # wall-clock stamps
    assert any(abs(m.velocity[0]) > 0.01 for m in msgs)


@pytest.mark.parametrize("params, words", [
    ({"scenario": "motorway"}, ["motorway", "less", "iso_H", "sweep"]),
    ({"speed": -2.0}, ["speed"]),
    ({"depht": 0.1}, ["depht", "valid", "coherence"]),
    ({"scenario": "pothole", "base": "iso_Z"}, ["iso_Z", "flat", "iso_A"]),
    ({"mode": "fast"}, ["lockstep", "realtime"]),
])
def test_invalid_configuration_is_refused_at_start(nodes, params, words):
    proc = nodes.start("road_rig_node", params=params)
    assert _wait_exit(proc, 30) == 2
    out = nodes.output(proc)
    for word in words:
        assert word in out


def test_help(nodes):
    proc = nodes.start("road_rig_node", "--help")
    assert _wait_exit(proc, 30) == 0
    assert "lookahead_steps" in nodes.output(proc)
