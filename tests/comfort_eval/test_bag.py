"""comfort_eval.bag: writing, reading, errors, repair; checked against rosbags and mcap."""

import shutil
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from comfort_eval.bag import (
    BagError,
    BagReader,
    BagWriter,
    qos_dict,
    repair,
    serialize,
    to_rosbags,
)

DT_NS = 2_500_000
STORE = get_typestore(Stores.ROS2_JAZZY)
JS = STORE.types["sensor_msgs/msg/JointState"]
IMU = STORE.types["sensor_msgs/msg/Imu"]
HEADER = STORE.types["std_msgs/msg/Header"]
TIME = STORE.types["builtin_interfaces/msg/Time"]
STATE, ACCEL = "/cab/suspension/state", "/cab/imu/b_pillar"


def stamp(ns):
    return TIME(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def joint_state(k):
    return JS(
        header=HEADER(stamp=stamp(k * DT_NS), frame_id=""),
        name=["fl_upper", "fr_upper"],
        position=np.array([0.001 * k, -0.001 * k]),
        velocity=np.array([1.0, 2.0]),
        effort=np.array([], dtype=np.float64),
    )


def imu(k):
    return IMU(
        header=HEADER(stamp=stamp(k * DT_NS), frame_id="b_pillar"),
        orientation=STORE.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.zeros(9),
        angular_velocity=STORE.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=STORE.types["geometry_msgs/msg/Vector3"](x=0.5, y=0.0, z=k * 1e-3),
        linear_acceleration_covariance=np.zeros(9),
    )


def write_bag(path, steps=1000, **kw):
    """A 400 Hz bag of two topics, `steps` steps; returns the writer (closed)."""
    with BagWriter(path, **kw) as w:
        w.add_topic(
            STATE, "sensor_msgs/msg/JointState", qos_profiles=[qos_dict(reliability="reliable")]
        )
        w.add_topic(ACCEL, "sensor_msgs/msg/Imu")
        for k in range(steps):
            w.write_message(STATE, k * DT_NS, joint_state(k))
            w.write(ACCEL, k * DT_NS, serialize(imu(k)))
    return w


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """A closed 3.5 s bag (1400 steps of two topics), shared read-only by several tests."""
    path = tmp_path_factory.mktemp("bags") / "good"
    write_bag(path, steps=1400)
    return path


def test_roundtrip_attributes_counts_and_order(tmp_path):
    write_bag(tmp_path / "b", steps=1000)
    r = BagReader(tmp_path / "b")
    assert r.topics == {STATE: "sensor_msgs/msg/JointState", ACCEL: "sensor_msgs/msg/Imu"}
    assert r.counts == {STATE: 1000, ACCEL: 1000}
    assert r.message_count == 2000
    assert r.duration == pytest.approx(999 * 0.0025)
    got = list(r.messages([STATE]))
    assert [t for _, t, _ in got] == [k * DT_NS for k in range(1000)]
    _, _, m = got[123]
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (0, 123 * DT_NS)
    assert list(m.name) == ["fl_upper", "fr_upper"]
    assert m.position[0] == pytest.approx(0.123)
    last = [m for topic, _, m in r.messages() if topic == ACCEL][-1]
    assert last.linear_acceleration.z == pytest.approx(0.999)
    times = [t for _, t, _ in r.messages()]
    assert times == sorted(times)
    with pytest.raises(BagError, match="no topic /nope"):
        list(r.messages(["/nope"]))


def test_independent_readers_agree(tmp_path):
    write_bag(tmp_path / "b", steps=600)
    with AnyReader([tmp_path / "b"], default_typestore=STORE) as ar:
        counts = {c.topic: c.msgcount for c in ar.connections}
        zs = [
            ar.deserialize(raw, c.msgtype).linear_acceleration.z
            for c, _, raw in ar.messages()
            if c.topic == ACCEL
        ]
        qos = next(c for c in ar.connections if c.topic == STATE).ext.offered_qos_profiles
    assert counts == {STATE: 600, ACCEL: 600}
    assert zs == pytest.approx([k * 1e-3 for k in range(600)])
    assert qos[0].reliability == QosReliability.RELIABLE
    assert qos[0].durability == QosDurability.VOLATILE
    mcap_file = next((tmp_path / "b").glob("*.mcap"))
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        n = 0
        for *_, decoded in reader.iter_decoded_messages(topics=[STATE]):
            assert decoded.position[0] == pytest.approx(0.001 * n)
            n += 1
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
    assert n == 600
    ch = next(c for c in summary.channels.values() if c.topic == STATE)
    assert ch.message_encoding == "cdr"
    assert ch.metadata["topic_type_hash"] == STORE.hash_rihs01("sensor_msgs/msg/JointState")
    assert yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"
    assert summary.schemas[ch.schema_id].encoding == "ros2msg"


def test_metadata_as_rosbag2_writes_it(tmp_path):
    """Same fields and values as rosbags' rosbag2 v9 writer, but ros_distro jazzy."""
    write_bag(tmp_path / "ours", steps=50, custom_data={"scenario": "iso8608_c"})
    ref = tmp_path / "ref"
    with Writer(ref, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        w.set_custom_data("scenario", "iso8608_c")
        conns = {
            STATE: w.add_connection(
                STATE,
                "sensor_msgs/msg/JointState",
                typestore=STORE,
                offered_qos_profiles=_rosbags_qos(),
            ),
            ACCEL: w.add_connection(
                ACCEL, "sensor_msgs/msg/Imu", typestore=STORE, offered_qos_profiles=_rosbags_qos()
            ),
        }
        for k in range(50):
            w.write(conns[STATE], k * DT_NS, serialize(joint_state(k)))
            w.write(conns[ACCEL], k * DT_NS, serialize(imu(k)))
    ours = yaml.safe_load((tmp_path / "ours" / "metadata.yaml").read_text())
    theirs = yaml.safe_load((ref / "metadata.yaml").read_text())
    a, b = ours["rosbag2_bagfile_information"], theirs["rosbag2_bagfile_information"]
    assert list(ours) == ["rosbag2_bagfile_information"]
    assert set(a) == set(b)
    assert a["ros_distro"] == "jazzy"
    for key in (
        "version",
        "storage_identifier",
        "duration",
        "starting_time",
        "message_count",
        "compression_format",
        "compression_mode",
        "custom_data",
    ):
        assert a[key] == b[key], key
    assert a["version"] == 9 and a["storage_identifier"] == "mcap"
    assert a["relative_file_paths"] == [a["files"][0]["path"]]
    assert (tmp_path / "ours" / a["relative_file_paths"][0]).exists()
    assert {k: v for k, v in a["files"][0].items() if k != "path"} == {
        k: v for k, v in b["files"][0].items() if k != "path"
    }
    assert a["topics_with_message_count"] == b["topics_with_message_count"]


def _rosbags_qos():
    """rosbags' Qos equal to qos_dict(reliability="reliable") (infinite durations)."""
    inf = QosTime(9223372036, 854775807)
    return [
        Qos(
            QosHistory.UNKNOWN,
            0,
            QosReliability.RELIABLE,
            QosDurability.VOLATILE,
            inf,
            inf,
            QosLiveliness.AUTOMATIC,
            inf,
            False,
        )
    ]


def test_rclpy_messages_serialised_without_trailing_bytes(tmp_path):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from cabrig_common import msgs

    m = msgs.joint_state(["a", "b"], 7 * DT_NS, position=[1.5, -2.0], effort=[3.0, 4.0])
    cdr = serialize(m)
    assert deserialize_message(cdr, JointState) == m
    assert cdr == serialize(to_rosbags(m))
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/js", "sensor_msgs/msg/JointState")
        w.write_message("/js", 7 * DT_NS, m)
    ((_, t, got),) = BagReader(tmp_path / "b").messages()
    assert t == 7 * DT_NS and list(got.effort) == [3.0, 4.0] and list(got.name) == ["a", "b"]
    with AnyReader([tmp_path / "b"], default_typestore=STORE) as ar:  # strict CDR reader
        for c, _, raw in ar.messages():
            assert list(ar.deserialize(raw, c.msgtype).position) == [1.5, -2.0]


def test_chunks_span_at_most_one_second(good):
    r = BagReader(good)  # 3.5 s
    chunks = r._summary.chunk_indexes
    assert len(chunks) == 4
    for c in chunks:
        assert c.message_end_time - c.message_start_time < 1_000_000_000
        assert c.compression == "zstd"


def _peak_reading(path, steps) -> int:
    cdr = serialize(joint_state(1))
    with BagWriter(path) as w:
        w.add_topic(STATE, "sensor_msgs/msg/JointState")
        for k in range(steps):
            w.write(STATE, k * DT_NS, cdr)
    r = BagReader(path)
    tracemalloc.start()
    try:
        n = sum(1 for _ in r.messages(raw=True))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert n == steps
    return peak


def test_streams_with_bounded_memory(tmp_path):
    """Reading a 4x longer bag (16 s vs 4 s, chunk by chunk) needs no more memory."""
    short = _peak_reading(tmp_path / "short", 1600)
    long = _peak_reading(tmp_path / "long", 6400)
    assert long < 1.3 * short


def test_writer_refuses_used_dir_bad_topics_and_times(tmp_path):
    used = tmp_path / "used"
    used.mkdir()
    (used / "x").write_text("")
    with pytest.raises(BagError, match="not an empty directory"):
        BagWriter(used)
    empty = tmp_path / "empty"
    empty.mkdir()
    w = BagWriter(empty)  # an empty directory is fine
    with pytest.raises(BagError, match="unknown message type"):
        w.add_topic("/x", "nope_msgs/msg/Nope")
    with pytest.raises(BagError, match="was not added"):
        w.write("/x", 0, b"")
    w.add_topic("/s", "std_msgs/msg/String")
    with pytest.raises(BagError, match="already added as std_msgs/msg/String"):
        w.add_topic("/s", "sensor_msgs/msg/Imu")
    with pytest.raises(BagError, match="negative log time"):
        w.write("/s", -1, serialize(STORE.types["std_msgs/msg/String"](data="x")))
    w.close()
    w.close()  # idempotent
    with pytest.raises(BagError, match="closed"):
        w.add_topic("/t", "std_msgs/msg/String")


def test_reader_errors_name_file_and_problem(tmp_path):
    with pytest.raises(BagError, match="no such bag directory"):
        BagReader(tmp_path / "missing")
    (tmp_path / "plain").mkdir()
    with pytest.raises(BagError, match=r"metadata.yaml: missing.*not a bag"):
        BagReader(tmp_path / "plain")
    (tmp_path / "file").write_text("x")
    with pytest.raises(BagError, match="is a file"):
        BagReader(tmp_path / "file")
    bad = tmp_path / "badmeta"
    bad.mkdir()
    (bad / "metadata.yaml").write_text("just: [text")
    with pytest.raises(BagError, match="badmeta/metadata.yaml: not rosbag2 metadata"):
        BagReader(bad)
    empty = tmp_path / "empty"
    BagWriter(empty).close()
    with pytest.raises(BagError, match="empty bag"):
        BagReader(empty)


def test_truncated_and_corrupt_bags(tmp_path, good):
    mcap_file = next(good.glob("*.mcap"))
    data = mcap_file.read_bytes()
    cut = tmp_path / "cut"
    shutil.copytree(good, cut)
    (cut / mcap_file.name).write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match=r"truncated.*run `comfort_eval repair .*cut`"):
        BagReader(cut)
    # a flipped byte inside the first chunk's data: the CRC catches it while reading
    chunk0 = BagReader(good)._summary.chunk_indexes[0]
    bad = tmp_path / "bad"
    shutil.copytree(good, bad)
    flipped = bytearray(data)
    flipped[chunk0.chunk_start_offset + chunk0.chunk_length // 2] ^= 0xFF
    (bad / mcap_file.name).write_bytes(bytes(flipped))
    with pytest.raises(BagError, match="corrupt data.*repair"):
        list(BagReader(bad).messages())


@pytest.mark.parametrize("fraction", [0.3, 0.62, 0.97])
def test_repair_keeps_exactly_the_complete_chunks(tmp_path, good, fraction):
    ref = BagReader(good)
    mcap_file = next(good.glob("*.mcap"))
    data = mcap_file.read_bytes()
    end = int(len(data) * fraction)
    complete = [
        c for c in ref._summary.chunk_indexes if c.chunk_start_offset + c.chunk_length <= end
    ]
    kept_until = max(c.message_end_time for c in complete)
    expected = [(tp, t) for tp, t, _ in ref.messages(raw=True) if t <= kept_until]

    bag = tmp_path / "killed"
    bag.mkdir()
    (bag / mcap_file.name).write_bytes(data[:end])  # no metadata.yaml: killed before close
    with pytest.raises(BagError, match="repair"):
        BagReader(bag)
    report = repair(bag)
    assert report.rebuilt and report.chunks_recovered == len(complete)
    assert "truncated" in report.problem
    assert report.lost_bytes > 0 and "lost" in str(report)
    r = BagReader(bag)
    assert [(tp, t) for tp, t, _ in r.messages(raw=True)] == expected
    assert report.messages_recovered == len(expected) == r.message_count
    assert r.end_ns == kept_until == report.end_ns
    assert r.qos_profiles(STATE) == ref.qos_profiles(STATE)
    assert r.type_hash(ACCEL) == ref.type_hash(ACCEL)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == len(expected)
    with AnyReader([bag], default_typestore=STORE) as ar:
        assert sum(1 for _ in ar.messages()) == len(expected)
    # a second repair finds nothing to do
    again = repair(bag)
    assert not again.rebuilt and again.lost_bytes == 0 and "nothing lost" in str(again)


def test_repair_rebuilds_missing_metadata_of_intact_mcap(tmp_path):
    write_bag(tmp_path / "b", steps=300)
    before = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())
    (tmp_path / "b" / "metadata.yaml").unlink()
    report = repair(tmp_path / "b")
    assert not report.rebuilt and "metadata.yaml missing" in report.problem
    after = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())
    assert after == before


def test_repair_of_hopeless_dirs(tmp_path):
    with pytest.raises(BagError, match="no such bag directory"):
        repair(tmp_path / "none")
    (tmp_path / "x").mkdir()
    with pytest.raises(BagError, match="expected one .mcap"):
        repair(tmp_path / "x")
    (tmp_path / "x" / "x.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\0" * 5)
    with pytest.raises(BagError, match="nothing to recover"):
        repair(tmp_path / "x")
    assert Path(tmp_path / "x" / "x.mcap").exists()


def test_log_time_order_across_overlapping_chunks(tmp_path):
    """Road samples logged 40 steps ahead of the state overlap the next chunk: the reader
    merges chunks into log-time order, like the mcap library's own reader."""
    with BagWriter(tmp_path / "b") as w:
        w.add_topic(STATE, "sensor_msgs/msg/JointState")
        w.add_topic("/road/posts", "sensor_msgs/msg/JointState")
        for k in range(1200):
            w.write_message(STATE, k * DT_NS, joint_state(k))
            w.write_message("/road/posts", (k + 40) * DT_NS, joint_state(k + 40))
    r = BagReader(tmp_path / "b")
    ours = [(tp, t) for tp, t, _ in r.messages(raw=True)]
    assert [t for _, t in ours] == sorted(t for _, t in ours)
    with open(r.mcap_path, "rb") as f:
        theirs = [(c.topic, m.log_time) for _, c, m in make_reader(f).iter_messages()]
    assert ours == theirs
    assert [t for _, t, _ in r.messages(["/road/posts"], raw=True)] == [
        (k + 40) * DT_NS for k in range(1200)
    ]


def test_reads_a_bag_written_by_rosbags_with_a_type_of_its_own(tmp_path):
    """A foreign bag (rosbags' writer) with a type unknown to the Jazzy typestore: the type is
    registered from the bag's own schema."""
    from rosbags.typesys import get_types_from_msg

    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(
        get_types_from_msg(
            "std_msgs/Header header\nfloat64[] values\nstring note", "cabrig_test/msg/Sample"
        )
    )
    sample = store.types["cabrig_test/msg/Sample"]
    with Writer(tmp_path / "foreign", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/sample", "cabrig_test/msg/Sample", typestore=store)
        for k in range(5):
            msg = sample(
                header=HEADER(stamp=stamp(k * DT_NS), frame_id=""),
                values=np.array([k, 2.0 * k]),
                note=f"n{k}",
            )
            w.write(conn, k * DT_NS, store.serialize_cdr(msg, "cabrig_test/msg/Sample"))
    r = BagReader(tmp_path / "foreign")
    assert r.topics == {"/sample": "cabrig_test/msg/Sample"}
    got = list(r.messages())
    assert [m.note for _, _, m in got] == [f"n{k}" for k in range(5)]
    assert list(got[3][2].values) == [3.0, 6.0]
    assert got[3][2].header.stamp.nanosec == 3 * DT_NS
