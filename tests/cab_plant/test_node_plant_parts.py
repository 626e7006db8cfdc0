"""plant_node's parts without a ROS graph: CDR templates, input checks, the road buffer."""

import math
import struct

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from cab_plant.plant_node_cdr import (
    ClockCdr,
    ImuCdr,
    JointStateCdr,
    JointStateParser,
    MalformedCdr,
    parse_joint_state,
    stamp_bytes,
)
from cab_plant.plant_node_io import IMUS, InvalidInput, JointReader
from cab_plant.plant_node_road import RoadBuffer
from cab_plant.truck import NOISE_SCALE, imu_covariance
from cabrig_common import names
from cabrig_common.msgs import joint_state

TS = get_typestore(Stores.ROS2_JAZZY)
STAMP = 12 * 10**9 + 502_500_000


def _rosbags_bytes(typ: str, **fields) -> bytes:
    """The same message serialized by an independent CDR encoder (rosbags)."""
    cls = TS.types[typ]
    return bytes(TS.serialize_cdr(cls(**fields), typ))


def _header(frame_id):
    Time, Header = TS.types["builtin_interfaces/msg/Time"], TS.types["std_msgs/msg/Header"]
    return Header(stamp=Time(sec=12, nanosec=502_500_000), frame_id=frame_id)


@pytest.mark.parametrize("fields", [("position", "velocity"), ("effort",),
                                    ("position", "velocity", "effort")])
def test_joint_state_template_matches_rosbags_and_rclpy(fields):
    joints = names.STATE_NAMES if len(fields) == 2 else names.CORNERS
    m = JointStateCdr("cab_suspension", joints, fields)
    rng = np.random.default_rng(1)
    want = {f: rng.normal(size=len(joints)) if f in fields else np.zeros(0)
            for f in ("position", "velocity", "effort")}
    m.parts[m.stamp] = stamp_bytes(STAMP)
    for f in fields:
        m.parts[m.values[f]] = want[f].tobytes()
    raw = m.data()
    ref = _rosbags_bytes("sensor_msgs/msg/JointState", header=_header("cab_suspension"),
                         name=list(joints), **want)
    assert raw == ref
    msg = deserialize_message(raw, JointState)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 502_500_000)
    assert msg.name == list(joints)
    for f in ("position", "velocity", "effort"):
        assert list(getattr(msg, f)) == want[f].tolist()


def test_imu_and_clock_templates_match_rosbags():
    cov = {"orientation": np.eye(3).ravel() * 1e-6, "angular_velocity": np.eye(3).ravel() * 2e-6,
           "linear_acceleration": np.eye(3).ravel() * 3e-4}
    m = ImuCdr("cab_imu_b_pillar", cov)
    m.parts[m.stamp] = stamp_bytes(STAMP)
    m.parts[m.orientation] = struct.pack("<4d", 0.1, -0.2, 0.3, math.sqrt(1 - 0.14))
    m.parts[m.angular_velocity] = struct.pack("<3d", 1.0, 2.0, 3.0)
    m.parts[m.linear_acceleration] = struct.pack("<3d", -4.0, 5.0, 9.81)
    V3, Q = TS.types["geometry_msgs/msg/Vector3"], TS.types["geometry_msgs/msg/Quaternion"]
    ref = _rosbags_bytes(
        "sensor_msgs/msg/Imu", header=_header("cab_imu_b_pillar"),
        orientation=Q(x=0.1, y=-0.2, z=0.3, w=math.sqrt(1 - 0.14)),
        orientation_covariance=cov["orientation"],
        angular_velocity=V3(x=1.0, y=2.0, z=3.0),
        angular_velocity_covariance=cov["angular_velocity"],
        linear_acceleration=V3(x=-4.0, y=5.0, z=9.81),
        linear_acceleration_covariance=cov["linear_acceleration"])
    assert m.data() == ref
    msg = deserialize_message(m.data(), Imu)
    assert msg.linear_acceleration.z == 9.81 and msg.orientation.y == -0.2
    c = ClockCdr()
    c.parts[c.stamp] = stamp_bytes(STAMP)
    Time = TS.types["builtin_interfaces/msg/Time"]
    assert c.data() == _rosbags_bytes("rosgraph_msgs/msg/Clock",
                                      clock=Time(sec=12, nanosec=502_500_000))
    assert deserialize_message(c.data(), Clock).clock.sec == 12
    m.parts[m.orientation] = struct.pack("<3d", 0.1, -0.2, 0.3)  # one value short
    with pytest.raises(ValueError, match="wrong length"):
        m.data()


def test_joint_reader_orders_and_classifies():
    r = JointReader(names.CORNERS, ("effort",))
    (got,) = r.read(joint_state(names.CORNERS, 0, effort=[1, 2, 3, 4]))
    assert list(got) == [1, 2, 3, 4]
    (got,) = r.read(joint_state(["rr", "fl", "rl", "fr"], 0, effort=[4, 1, 3, 2]))
    assert list(got) == [1, 2, 3, 4]
    two = JointReader(names.CORNERS, ("position", "velocity"))
    pos, vel = two.read(joint_state(["rr", "fl", "rl", "fr"], 0, [4, 1, 3, 2], [8, 5, 7, 6]))
    assert list(pos) == [1, 2, 3, 4] and list(vel) == [5, 6, 7, 8]
    with pytest.raises(InvalidInput, match="velocity has 3 values"):
        two.read(joint_state(names.CORNERS, 0, [0] * 4, [0] * 3))
    cases = {
        "unknown_names": joint_state(["fl", "fr", "rl", "xx"], 0, effort=[0] * 4),
        "wrong_length": joint_state(names.CORNERS, 0, effort=[0] * 3),
        "not_finite": joint_state(names.CORNERS, 0, effort=[0, math.inf, 0, 0]),
    }
    cases["unknown_names_dup"] = joint_state(["fl", "fl", "rl", "rr"], 0, effort=[0] * 4)
    cases["not_finite_nan"] = joint_state(["rr", "fl", "rl", "fr"], 0, effort=[0, 0, math.nan, 0])
    for reason, msg in cases.items():
        with pytest.raises(InvalidInput) as err:
            r.read(msg)
        assert reason.startswith(err.value.reason)


def test_road_buffer_steps_and_grid():
    assert RoadBuffer.step_of(7 * names.DT_NS) == 7
    assert RoadBuffer.step_of(7 * names.DT_NS + 1) is None
    b = RoadBuffer()
    b.add_posts(3, np.ones(4), np.zeros(4))
    assert b.get(3) is None and b.missing(3) == ["steering"]
    b.add_steering(3, 0.1)
    road = b.get(3)
    assert road.steering == 0.1 and list(road.z) == [1.0] * 4
    b.discard(3)
    assert not b.has(3) and b.missing(3) == ["posts", "steering"]


@pytest.mark.parametrize("frame_id", ["", "a", "abc", "base_link_x"])
def test_parse_joint_state_reads_what_rclpy_and_rosbags_write(frame_id):
    cases = [
        joint_state(names.CORNERS, STAMP, effort=[1.5, -2.0, 3.25, 4.0]),
        joint_state(["rr", "fl", "a_long_joint_name", "x"], 7, [1.0, 2, 3, 4], [], [5, 6, 7, 8]),
        joint_state(names.POST_NAMES, 0, [0.01] * 4, [-0.2] * 4),
        joint_state(names.STEERING_NAMES, 2**31 * 10**9 - 1, [0.5]),
        joint_state([], 5),
    ]
    for msg in cases:
        msg.header.frame_id = frame_id
        for raw in (serialize_message(msg), _rosbags_bytes(
                "sensor_msgs/msg/JointState", header=TS.types["std_msgs/msg/Header"](
                    stamp=TS.types["builtin_interfaces/msg/Time"](
                        sec=msg.header.stamp.sec, nanosec=msg.header.stamp.nanosec),
                    frame_id=frame_id),
                name=list(msg.name), position=np.array(msg.position),
                velocity=np.array(msg.velocity), effort=np.array(msg.effort))):
            got = parse_joint_state(raw)
            assert got.stamp_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            assert got.name == tuple(msg.name)
            for f in ("position", "velocity", "effort"):
                assert getattr(got, f) == tuple(getattr(msg, f))


def test_parse_joint_state_refuses_malformed_bytes():
    raw = serialize_message(joint_state(names.CORNERS, STAMP, effort=[1.0] * 4))
    for bad in (raw[:30], raw[:-40], b"\x00\x00" + raw[2:], b"", raw[:4]):
        with pytest.raises(MalformedCdr):
            parse_joint_state(bad)
    huge = bytearray(raw)  # frame_id "": the name count is at 4 + 16
    struct.pack_into("<I", huge, 4 + 16, 10**9)  # absurd name count
    with pytest.raises(MalformedCdr):
        parse_joint_state(bytes(huge))


def test_joint_state_parser_equals_parse_joint_state_on_a_stream():
    """The cached-layout parser reads what parse_joint_state reads, also when the layout
    changes under the same size (other names, another split of the values over the fields)
    and for malformed bytes after a good message."""
    parse = JointStateParser()
    msgs = [joint_state(names.CORNERS, k * names.DT_NS, effort=[k, -k, 0.5 * k, 1.0])
            for k in range(3)]
    msgs += [joint_state(["fr", "fl", "rl", "rr"], 9, effort=[1.0, 2, 3, 4]),
             joint_state(names.CORNERS, 10, [1.0, 2, 3, 4]),
             joint_state(names.CORNERS, 11, [], [1.0, 2, 3, 4]),
             joint_state(names.CORNERS, 12, effort=[math.nan, 2, 3, 4]),
             joint_state(names.CORNERS, 13, effort=[5.0, 6, 7, 8]),
             joint_state(names.CORNERS, 14, [1.0] * 4, [2.0] * 4),
             joint_state(names.CORNERS, 15, [1.0] * 4, [], [3.0] * 4),  # same size and head
             joint_state(names.CORNERS, 16, [1.0] * 4, [], [4.0] * 4)]
    for msg in msgs:
        raw = serialize_message(msg)
        want, got = parse_joint_state(raw), parse(raw)
        assert (got.stamp_ns, got.name) == (want.stamp_ns, want.name)
        for f in ("position", "velocity", "effort"):
            np.testing.assert_array_equal(getattr(got, f), getattr(want, f))
    with pytest.raises(MalformedCdr):
        parse(b"\x00\x00" + raw[2:])
    with pytest.raises(MalformedCdr):
        parse(raw[:-40])


def test_imu_covariance_is_the_model_noise_variance():
    cov = imu_covariance(0.2)
    assert set(cov) == set(IMUS)
    c = cov["b_pillar"]
    assert np.allclose(np.reshape(c["linear_acceleration"], (3, 3)),
                       np.eye(3) * (0.2 * NOISE_SCALE["acc"]) ** 2)
    assert np.allclose(np.reshape(c["angular_velocity"], (3, 3)),
                       np.eye(3) * (0.2 * NOISE_SCALE["gyro"]) ** 2)
    assert not np.any(c["orientation"])
