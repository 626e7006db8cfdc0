"""comfort_eval.recorder: log-time policy and progress, on CDR bytes (no ROS graph)."""

import pytest
from rosbags.typesys import Stores, get_typestore

from cabrig_common.cdr import leading_stamp_ns
from comfort_eval.bag import BagReader, BagWriter, serialize
from comfort_eval.recorder import Recording, has_leading_stamp

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types["builtin_interfaces/msg/Time"]
H = STORE.types["std_msgs/msg/Header"]
STATE = "/cab/suspension/state"


def js(ns):
    return STORE.types["sensor_msgs/msg/JointState"](
        header=H(stamp=T(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="x"),
        name=[],
        position=[],  # plain lists: serialize() converts them
        velocity=[],
        effort=[],
    )


@pytest.mark.parametrize(
    ("msgtype", "stamped"),
    [
        ("sensor_msgs/msg/JointState", True),
        ("sensor_msgs/msg/Imu", True),
        ("diagnostic_msgs/msg/DiagnosticArray", True),
        ("rosgraph_msgs/msg/Clock", True),
        ("std_msgs/msg/String", False),
        ("geometry_msgs/msg/Vector3", False),
        ("nope_msgs/msg/Nope", False),
    ],
)
def test_leading_stamp_types(msgtype, stamped):
    assert has_leading_stamp(msgtype) is stamped


def test_leading_stamp_read_from_cdr_equals_deserialised():
    for ns in (0, 2_500_000, 3 * 10**9 + 7, 1_797_184_001_376_441_628):
        cdr = serialize(js(ns))
        m = STORE.deserialize_cdr(cdr, "sensor_msgs/msg/JointState")
        assert leading_stamp_ns(cdr) == ns == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
    clock = serialize(STORE.types["rosgraph_msgs/msg/Clock"](clock=T(sec=5, nanosec=1)))
    assert leading_stamp_ns(clock) == 5 * 10**9 + 1


def _recording(tmp_path, mode, now):
    w = BagWriter(tmp_path / mode)
    rec = Recording(w, lambda: now[0], mode, STATE)
    rec.add_topic(STATE, "sensor_msgs/msg/JointState")
    rec.add_topic("/active", "std_msgs/msg/String")
    return rec


def test_stamp_mode_logs_header_stamps_and_receive_time_for_unstamped(tmp_path):
    now = [7_000_000]  # the receive clock lags the stamps (the /clock race)
    rec = _recording(tmp_path, "stamp", now)
    for k in (0, 1, 3, 2):  # out-of-order delivery keeps the exact stamps
        assert rec.store(STATE, serialize(js(k * 2_500_000))) == k * 2_500_000
    assert rec.progress_ns == 3 * 2_500_000  # the newest, not the last
    assert rec.store("/active", serialize(STORE.types["std_msgs/msg/String"](data="a"))) == now[0]
    now[0] = 5 * 10**9
    rec.store(STATE, serialize(js(4 * 10**9)))
    assert rec.store(STATE, serialize(js(0))) == now[0]  # unset header late in the run
    assert rec.progress_ns == 4 * 10**9
    assert rec.stats[STATE].messages == 6
    rec.close()
    times = [t for _, t, _ in BagReader(tmp_path / "stamp").messages([STATE], raw=True)]
    assert times == [0, 2_500_000, 5_000_000, 7_500_000, 4 * 10**9, 5 * 10**9]


def test_receive_mode_logs_receive_time_progress_still_stamp(tmp_path):
    now = [10**9 - 123]  # the receive clock just behind the stamp (a plausible stamp)
    rec = _recording(tmp_path, "receive", now)
    assert rec.store(STATE, serialize(js(10**9))) == 10**9 - 123
    assert rec.progress_ns == 10**9
    with pytest.raises(ValueError, match="valid: stamp, receive"):
        Recording(rec.writer, lambda: 0, "wall")
    rec.close()


def test_progress_waits_for_the_slowest_plant_topic(tmp_path):
    """A lagging per-step topic (a DDS repair pending) holds the progress back."""
    w = BagWriter(tmp_path / "g")
    rec = Recording(w, lambda: 0, "stamp", STATE, gate=("/imu", "/clock"))
    for topic in (STATE, "/imu", "/clock"):
        rec.add_topic(topic, "sensor_msgs/msg/JointState")
    rec.add_topic("/cmd", "sensor_msgs/msg/JointState")
    rec.expect("/imu")  # published (matched), nothing delivered yet
    rec.expect("/cmd")  # not a gate topic: ignored
    rec.store(STATE, serialize(js(0)))
    assert rec.progress_ns is None  # /imu has not delivered step 0
    rec.store("/imu", serialize(js(0)))
    assert rec.progress_ns == 0
    for k in range(1, 6):
        rec.store(STATE, serialize(js(k * 2_500_000)))
    rec.store("/imu", serialize(js(2 * 2_500_000)))
    assert rec.progress_ns == 2 * 2_500_000  # /clock has not delivered: not waited for
    rec.store("/clock", serialize(js(1 * 2_500_000)))
    assert rec.progress_ns == 2 * 2_500_000  # never goes back
    rec.store("/clock", serialize(js(9 * 2_500_000)))
    rec.store("/imu", serialize(js(9 * 2_500_000)))
    assert rec.progress_ns == 5 * 2_500_000  # the state itself is the newest bound
    rec.store("/cmd", serialize(js(99 * 2_500_000)))
    assert rec.progress_ns == 5 * 2_500_000
    rec.close()
