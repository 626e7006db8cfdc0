"""bag_recorder_node against a live graph: counts, two independent readers, progress, signals."""

import signal
import threading
import time
from pathlib import Path

import pytest
import yaml
from conftest import wait_for
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from rosutil import TestNode
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String

from cabrig_common import msgs, names, qos
from comfort_eval.bag import BagError, BagReader, repair

CMD = names.controller_command_topic("test_ctl")
LOOP = (names.CLOCK, names.STATE, names.IMU_B_PILLAR, CMD)


class Plant:
    """A test-side publisher of the loop topics, stepping like the plant (stamps k * DT_NS)."""

    def __init__(self):
        self.t = TestNode("fake_plant")
        n = self.t.node
        self.pubs = {
            names.CLOCK: n.create_publisher(Clock, names.CLOCK, qos.STREAM),
            names.STATE: n.create_publisher(JointState, names.STATE, qos.STREAM),
            names.IMU_B_PILLAR: n.create_publisher(Imu, names.IMU_B_PILLAR, qos.STREAM),
            CMD: n.create_publisher(JointState, CMD, qos.STREAM),
        }
        self.active = n.create_publisher(String, names.CONTROLLER_ACTIVE, qos.LATCHED)
        self.active.publish(String(data="test_ctl"))
        self.progress_ns = -1
        self._cv = threading.Condition()
        n.create_subscription(Clock, names.RECORDER_PROGRESS, self._on_progress, qos.EVENTS)

    def _on_progress(self, msg):
        with self._cv:
            self.progress_ns = msgs.to_ns(msg.clock)
            self._cv.notify_all()

    def recorder_ready(self) -> bool:
        return self.t.node.count_publishers(names.RECORDER_PROGRESS) > 0

    def step(self, k: int):
        stamp = k * names.DT_NS
        c = Clock()
        c.clock = msgs.from_ns(stamp)
        self.pubs[names.CLOCK].publish(c)
        imu = Imu()
        imu.header.stamp = c.clock
        imu.linear_acceleration.z = 0.001 * k
        self.pubs[names.IMU_B_PILLAR].publish(imu)
        self.pubs[CMD].publish(msgs.joint_state(names.CORNERS, stamp, effort=[k, 0, 0, 0]))
        self.pubs[names.STATE].publish(
            msgs.joint_state(names.STATE_NAMES, stamp, position=[k] * 8, velocity=[0] * 8)
        )

    def run(self, steps: int, rate_hz: float | None = None, max_lead: int | None = None):
        """Publish steps 0..steps-1 at `rate_hz` (wall) or as fast as the recorder allows."""
        t0 = time.monotonic()
        for k in range(steps):
            if max_lead is not None:
                with self._cv:
                    ok = self._cv.wait_for(
                        lambda k=k: self.progress_ns >= (k - max_lead) * names.DT_NS, 20.0
                    )
                assert ok, f"recorder progress stuck at {self.progress_ns} ns, step {k}"
            if rate_hz:
                time.sleep(max(0.0, t0 + k / rate_hz - time.monotonic()))
            self.step(k)

    def wait_progress(self, stamp_ns: int, timeout: float = 20.0) -> bool:
        with self._cv:
            return self._cv.wait_for(lambda: self.progress_ns >= stamp_ns, timeout)

    def close(self):
        self.t.close()


@pytest.fixture
def plant(ros_domain):
    p = Plant()
    yield p
    p.close()


def start_recorder(nodes, bag: Path, plant: Plant, **params):
    params = {
        "bag": str(bag),
        "use_sim_time": True,
        "wait_for_topics": f"[{names.STATE}]",
        **params,
    }
    proc = nodes.start("bag_recorder_node", params=params)
    assert wait_for(plant.recorder_ready, 30.0), nodes.output(proc)
    return proc


def expected_stamps(steps):
    return [k * names.DT_NS for k in range(steps)]


def test_live_400hz_recorded_and_read_by_three_readers(nodes, plant, tmp_path):
    bag = tmp_path / "bag"
    proc = start_recorder(nodes, bag, plant)
    steps = 600  # 1.5 s at 400 Hz on four topics
    plant.run(steps, rate_hz=400.0)
    # SIGINT at once: the recorder stores what is still queued before it closes the bag
    assert nodes.stop(proc, signal.SIGINT) == 0, nodes.output(proc)

    r = BagReader(bag)
    for topic in LOOP:
        assert r.counts[topic] == steps, (topic, r.counts, nodes.output(proc))
    assert r.counts[names.CONTROLLER_ACTIVE] == 1  # the latched value, published before start
    assert r.topics[names.IMU_B_PILLAR] == "sensor_msgs/msg/Imu"
    # log times are the stamps: exactly k * DT_NS, in order, whatever the delivery order
    state = [(t, m) for _, t, m in r.messages([names.STATE])]
    assert [t for t, _ in state] == expected_stamps(steps)
    assert [msgs.to_ns(m.header.stamp) for _, m in state] == expected_stamps(steps)
    assert [m.position[0] for _, m in state] == list(range(steps))
    assert r.duration == pytest.approx((steps - 1) * names.DT)

    # independent reader 1: rosbags AnyReader (reads metadata.yaml and the MCAP)
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as ar:
        counts = {c.topic: c.msgcount for c in ar.connections}
        seen = {}
        for conn, _, raw in ar.messages():
            ar.deserialize(raw, conn.msgtype)
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
    assert counts == r.counts == seen
    # independent reader 2: the mcap library with the ROS 2 decoder (schemas from the file)
    with open(r.mcap_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        mc = {}
        last_z = None
        for _, channel, _, decoded in reader.iter_decoded_messages():
            mc[channel.topic] = mc.get(channel.topic, 0) + 1
            if channel.topic == names.IMU_B_PILLAR:
                last_z = decoded.linear_acceleration.z
        chunks = reader.get_summary().statistics.chunk_count
    assert mc == r.counts
    assert last_z == pytest.approx(0.001 * (steps - 1))
    assert chunks >= 2  # 2 s of data in chunks of at most 1 s

    # metadata: QoS as the publishers offered it, wire type hashes
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    active_qos = topics[names.CONTROLLER_ACTIVE]["topic_metadata"]["offered_qos_profiles"]
    assert active_qos[0]["durability"] == "transient_local"
    assert active_qos[0]["reliability"] == "reliable"
    state_meta = topics[names.STATE]["topic_metadata"]
    assert state_meta["offered_qos_profiles"][0]["durability"] == "volatile"
    assert state_meta["type_description_hash"] == (
        get_typestore(Stores.ROS2_JAZZY).hash_rihs01("sensor_msgs/msg/JointState")
    )
    assert topics[names.STATE]["message_count"] == steps
    assert info["message_count"] == r.message_count
    assert "recorder" in info["custom_data"]


def test_back_pressure_fast_run_loses_nothing_sigterm_closes(nodes, plant, tmp_path):
    """Steps as fast as the recorder's progress allows (lead 40): every message is stored.

    Also: SIGTERM closes the bag; a second recorder refuses an existing non-empty bag dir.
    """
    used = tmp_path / "used"
    used.mkdir()
    (used / "something").write_text("x")
    refused = nodes.start("bag_recorder_node", params={"bag": str(used)})
    invalid = nodes.start(
        "bag_recorder_node",
        params={"bag": str(tmp_path / "never"), "log_time": "wall", "depth": -1},
    )
    bag = tmp_path / "bag"
    proc = start_recorder(nodes, bag, plant)
    steps = 1600  # 4 s of sim time, as fast as the recorder allows
    t0 = time.monotonic()
    plant.run(steps, max_lead=40)
    wall = time.monotonic() - t0
    assert plant.wait_progress((steps - 1) * names.DT_NS), nodes.output(proc)
    assert nodes.stop(proc, signal.SIGTERM) == 0, nodes.output(proc)
    r = BagReader(bag)
    for topic in LOOP:
        assert r.counts[topic] == steps, (topic, r.counts, f"{steps * names.DT / wall:.1f}x rt")
    assert [t for _, t, _ in r.messages([names.STATE], raw=True)] == expected_stamps(steps)
    assert refused.wait(30) == 2
    assert "exists and is not an empty directory" in nodes.output(refused)
    assert list(used.iterdir()) == [used / "something"]
    assert invalid.wait(30) == 2
    text = nodes.output(invalid)
    assert "log_time: unknown value 'wall'; valid: stamp, receive" in text, text
    assert "depth: must be an integer in [1, 100000]" in text, text
    assert not (tmp_path / "never").exists()


def test_sigkill_leaves_readable_chunks_and_repair_restores(nodes, plant, tmp_path):
    """kill -9 mid-run (explicit topic list): complete chunks readable, repair restores."""
    bag = tmp_path / "bag"
    proc = start_recorder(nodes, bag, plant, topics="[" + ",".join(LOOP) + "]")
    steps = 1000  # 2.5 s of sim time: two complete 1 s chunks
    plant.run(steps, max_lead=40)
    assert plant.wait_progress((steps - 1) * names.DT_NS)
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)

    with pytest.raises(BagError, match="repair"):
        BagReader(bag)
    # the mcap library reads the file as it is, up to the last complete chunk
    mcap_file = next(bag.glob("*.mcap"))
    streamed = []
    with open(mcap_file, "rb") as f:
        try:
            for rec in StreamReader(f, validate_crcs=True).records:
                if type(rec).__name__ == "Message":
                    streamed.append(rec.log_time)
        except Exception:
            pass  # the truncated tail
    assert len(streamed) >= 4 * 400  # at least the first second of four loop topics

    report = repair(bag)
    assert report.chunks_recovered >= 2
    r = BagReader(bag)
    assert set(r.topics) == set(LOOP)  # exactly the topics asked for
    n = r.counts[names.STATE]
    assert n >= 400 and n <= steps
    assert report.counts[names.STATE] == n
    # what was recovered is a gap-free prefix of the run
    assert [t for _, t, _ in r.messages([names.STATE], raw=True)] == expected_stamps(n)
    assert r.message_count == len(streamed)  # exactly the complete chunks
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == r.message_count
    state = next(
        t for t in info["topics_with_message_count"] if t["topic_metadata"]["name"] == names.STATE
    )
    assert state["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    assert state["topic_metadata"]["offered_qos_profiles"][0]["reliability"] == "reliable"
    with AnyReader([bag]) as ar:
        assert sum(c.msgcount for c in ar.connections) == r.message_count


def test_real_plant_lockstep_with_back_pressure_loses_nothing(nodes, tmp_path):
    """plant + road rig + passive controller + damper_mux in lockstep, wait_for_recorder:=true:
    every message the plant published is in the bag, with exact step stamps.

    The plant waits for all three state subscribers (controller, mux, recorder), as rig.sh
    has it wait: with the default (one) it could publish state 0 before the controller's
    subscription matched; the controller never answered step 0, the plant stepped fail-safe
    after step_timeout and the bag's command topics began at step 1 (flaky under load)."""
    sim = {"use_sim_time": True}
    bag = tmp_path / "bag"
    duration = 2.0
    rec = nodes.start("bag_recorder_node", params={**sim, "bag": str(bag)})
    nodes.start("passive_controller", params={**sim, "preset": "passive"})
    nodes.start(
        "damper_mux",
        params={
            **sim,
            "controllers": "[passive]",
            "initial": "passive",
            "fallback": "passive",
            "command_timeout": 5.0,
        },
    )
    nodes.start("road_rig_node", params={**sim, "scenario": "less", "seed": 3})
    plant = nodes.start(
        "plant_node",
        params={
            **sim,
            "duration": duration,
            "step_timeout": 10.0,
            "startup_timeout": 60.0,
            "wait_for_recorder": True,
            "state_subscribers": 3,
        },
    )
    t0 = time.monotonic()
    assert plant.wait(120) == 0, nodes.output(plant)[-3000:]
    assert "within step_timeout" not in nodes.output(plant), nodes.output(plant)[-3000:]
    wall = time.monotonic() - t0
    steps = round(duration / names.DT) + 1  # states at t = 0 .. duration
    cmd = names.controller_command_topic("passive")
    # the controller's and the mux's answers to the last state may still be on their way
    time.sleep(1.0)
    assert nodes.stop(rec, signal.SIGINT) == 0, nodes.output(rec)
    r = BagReader(bag)
    plant_topics = (names.STATE, *names.IMU_TOPICS, names.DAMPER_APPLIED, names.END_STOPS)
    for topic in plant_topics:
        assert r.counts.get(topic) == steps, (topic, r.counts, nodes.output(rec))
    stamps = [t for _, t, _ in r.messages([names.STATE], raw=True)]
    assert stamps == expected_stamps(steps)
    for topic in (cmd, names.DAMPER_COMMAND):
        got = [t for _, t, _ in r.messages([topic], raw=True)]
        assert got == expected_stamps(len(got)) and len(got) >= steps - 1, (topic, len(got))
    assert r.counts[names.ROAD_POSTS] >= steps
    assert r.counts[names.CONTROLLER_ACTIVE] >= 1
    imu = [m for _, _, m in r.messages([names.IMU_B_PILLAR])]
    assert max(abs(m.linear_acceleration.z) for m in imu) > 0  # the road excites the cab
    print(
        f"real plant, lockstep with the recorder: {steps} steps in {wall:.1f} s wall "
        f"({duration / wall:.2f}x real time incl. start-up), {r.message_count} messages"
    )
