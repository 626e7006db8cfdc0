"""cabrig_common.cdr against independent encoders: rosbags' serializer (Jazzy typestore) byte for
byte, in both byte orders, and rclpy's serialize_message / deserialize_message. rclpy (these
wheels) leaves padding bytes uninitialised and appends trailing bytes (its size estimate; seen:
0-12), so its bytes must equal ours on every byte but the padding (where ours are zero) and
the tail; the decoders read its bytes too."""

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String

from cabrig_common import cdr, names
from cabrig_common.msgs import from_ns, joint_state

TS = get_typestore(Stores.ROS2_JAZZY)
TY = TS.types
JS, IMU = "sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu"
FIELDS = ("position", "velocity", "effort")
SETTINGS = settings(max_examples=80, deadline=None)
CLEAR = r"truncated|out of bounds|cannot fit|encapsulation|too short"

ascii_text = st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=13)
utf8_text = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\0"),
                    max_size=7)
text = ascii_text | utf8_text
stamps = st.integers(0, 2**31 * 10**9 - 1)
floats = st.floats(allow_nan=False, width=64)
values = st.lists(floats, max_size=5)


def _header(ns, frame_id):
    sec, nanosec = divmod(ns, 10**9)
    return TY["std_msgs/msg/Header"](stamp=TY["builtin_interfaces/msg/Time"](
        sec=sec, nanosec=nanosec), frame_id=frame_id)


def _rosbags(msg, typ, little=True) -> bytes:
    return bytes(TS.serialize_cdr(msg, typ, little_endian=little))


def _rosbags_joint_state(ns, frame_id, joints, pos=(), vel=(), eff=(), little=True) -> bytes:
    msg = TY[JS](header=_header(ns, frame_id), name=list(joints), position=np.array(pos, float),
                 velocity=np.array(vel, float), effort=np.array(eff, float))
    return _rosbags(msg, JS, little)


def _rosbags_imu(ns, frame_id, q, gyro, acc, cov=None, little=True) -> bytes:
    cov = cov or {f: np.zeros(9) for f in ("orientation", "angular_velocity",
                                             "linear_acceleration")}
    v3, quat = TY["geometry_msgs/msg/Vector3"], TY["geometry_msgs/msg/Quaternion"]
    msg = TY[IMU](header=_header(ns, frame_id), orientation=quat(*q),
                  orientation_covariance=np.asarray(cov["orientation"], float),
                  angular_velocity=v3(*gyro),
                  angular_velocity_covariance=np.asarray(cov["angular_velocity"], float),
                  linear_acceleration=v3(*acc),
                  linear_acceleration_covariance=np.asarray(cov["linear_acceleration"], float))
    return _rosbags(msg, IMU, little)


def _utf8(s: str) -> int:
    return len(s.encode())


def _assert_rclpy_equal_but_padding(ours: bytes, theirs: bytes, data_bytes: int):
    """`theirs` (rclpy) differs from `ours` only at padding (at most len - data_bytes bytes,
    where ours are zero) and by trailing bytes."""
    assert len(theirs) >= len(ours)
    diff = [i for i in range(len(ours)) if ours[i] != theirs[i]]
    assert all(ours[i] == 0 for i in diff)
    assert len(diff) <= len(ours) - data_bytes


def _joint_state_data_bytes(frame_id, joints, *fields) -> int:
    return (4 + 8 + 4 + _utf8(frame_id) + 1 + 4 + sum(5 + _utf8(j) for j in joints)
            + sum(4 + 8 * len(v) for v in fields))


# -- JointState -------------------------------------------------------------------------
@SETTINGS
@given(stamps, text, st.lists(text, max_size=6), values, values, values)
def test_joint_state_equals_rosbags_and_rclpy_and_decodes(ns, frame_id, joints, pos, vel, eff):
    ours = cdr.joint_state_cdr(ns, joints, pos, vel, eff, frame_id)
    assert ours == _rosbags_joint_state(ns, frame_id, joints, pos, vel, eff)
    msg = joint_state(joints, ns, pos, vel, eff)
    msg.header.frame_id = frame_id
    theirs = serialize_message(msg)
    _assert_rclpy_equal_but_padding(ours, theirs, _joint_state_data_bytes(
        frame_id, joints, pos, vel, eff))
    back = deserialize_message(ours, JointState)
    assert (back.header, back.name) == (msg.header, msg.name)
    for raw in (ours, theirs):
        got = cdr.parse_joint_state(raw)
        assert (got.stamp_ns, got.name) == (ns, tuple(joints))
        assert (got.position, got.velocity, got.effort) == (tuple(pos), tuple(vel), tuple(eff))
    with pytest.raises(cdr.MalformedCdr, match="not little-endian"):
        cdr.parse_joint_state(_rosbags_joint_state(ns, frame_id, joints, pos, vel, eff, False))


@pytest.mark.parametrize("joints, fields", [
    (names.STATE_NAMES, ("position", "velocity")), (names.CORNERS, ("effort",)),
    (names.CORNERS, FIELDS), (names.STEERING_NAMES, ("position",))])
def test_plant_templates_equal_rosbags(joints, fields):
    m = cdr.JointStateCdr("cab_suspension", joints, fields)
    rng = np.random.default_rng(1)
    want = {f: rng.normal(size=len(joints)) if f in fields else np.zeros(0) for f in FIELDS}
    m.parts[m.stamp] = cdr.stamp_bytes(12 * 10**9 + 502_500_000)
    for f in fields:
        m.parts[m.values[f]] = want[f].tobytes()
    assert m.data() == _rosbags_joint_state(12 * 10**9 + 502_500_000, "cab_suspension", joints,
                                            *want.values())
    m.parts[m.values[fields[0]]] = want[fields[0]][1:].tobytes()  # one value short
    with pytest.raises(ValueError, match="wrong length"):
        m.data()


@SETTINGS
@given(st.lists(ascii_text | utf8_text, min_size=1, max_size=5, unique=True),
       st.sets(st.sampled_from(FIELDS), min_size=1), st.integers(1, 6), st.data())
def test_joint_state_columns_read_every_encoder(joints, fields, n, data):
    """decode_joint_state of a batch mixing our bytes, rclpy's (padding not zeroed, trailing
    bytes) and rosbags' big-endian ones, the joints in any order."""
    fields = tuple(f for f in FIELDS if f in fields)
    rows = st.lists(floats, min_size=len(joints), max_size=len(joints))
    want = {f: np.array([data.draw(rows) for _ in range(n)]) for f in fields}
    ns = [data.draw(stamps) for _ in range(n)]
    order = data.draw(st.permutations(range(len(joints))))
    raws = []
    for k in range(n):
        sent = [joints[i] for i in order]
        v = {f: want[f][k][order] if f in fields else () for f in FIELDS}
        how = k % 3
        if how == 0:
            raws.append(cdr.joint_state_cdr(ns[k], sent, *v.values(), "cab"))
        elif how == 1:
            raws.append(serialize_message(joint_state(sent, ns[k], *v.values())))
        else:
            raws.append(_rosbags_joint_state(ns[k], "b", sent, *v.values(), little=False))
    got = cdr.decode_joint_state(raws, joints, fields)
    np.testing.assert_array_equal(got["stamp_ns"], ns)
    for f in fields:
        np.testing.assert_array_equal(got[f], want[f])


def test_joint_state_columns_reorder_and_mixed_layouts():
    corners = ("fl", "fr", "rl", "rr")
    raws = [cdr.joint_state_cdr(5, ("rr", "rl", "fr", "fl"), effort=(4, 3, 2, 1)),
            cdr.joint_state_cdr(6, corners, position=(1, 2, 3, 4), effort=(1, 2, 3, 4)),
            cdr.joint_state_cdr(7, corners, effort=(9, 8, 7, 6), frame_id="cab")]
    d = cdr.decode_joint_state(raws, corners, ("effort",))
    np.testing.assert_array_equal(d["effort"], [[1, 2, 3, 4], [1, 2, 3, 4], [9, 8, 7, 6]])
    np.testing.assert_array_equal(d["stamp_ns"], [5, 6, 7])
    with pytest.raises(cdr.LayoutError, match="position has 0 values"):
        cdr.decode_joint_state(raws, corners, ("position",))
    with pytest.raises(cdr.LayoutError, match="joint names"):
        cdr.decode_joint_state(raws, ("fl", "fr", "rl", "xx"), ("effort",))


def test_joint_state_columns_of_many_layouts_of_one_size():
    """1100 messages of one size whose frame ids all differ: each its own layout (more than
    the recursion limit), every value in place."""
    raws = [cdr.joint_state_cdr(k, ["a"], effort=[float(k)], frame_id=f"{k:04d}")
            for k in range(1100)]
    d = cdr.decode_joint_state(raws, ["a"], ("effort",))
    np.testing.assert_array_equal(d["effort"][:, 0], np.arange(1100))


def test_joint_state_parser_equals_parse_joint_state_on_a_stream():
    """The cached-layout parser reads what parse_joint_state reads, also when the layout
    changes under the same size (other names, another split of the values over the fields)
    and for malformed bytes after a good message."""
    parse = cdr.JointStateParser()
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
        want, got = cdr.parse_joint_state(raw), parse(raw)
        assert (got.stamp_ns, got.name) == (want.stamp_ns, want.name)
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(got, f), getattr(want, f))
    with pytest.raises(cdr.MalformedCdr):
        parse(b"\x00\x00" + raw[2:])
    with pytest.raises(cdr.MalformedCdr):
        parse(raw[:-40])


# -- Imu, Clock, String, stamps ---------------------------------------------------------
@SETTINGS
@given(stamps, text, st.lists(floats, min_size=10, max_size=10),
       st.lists(floats, min_size=27, max_size=27))
def test_imu_equals_rosbags_and_rclpy_and_decodes(ns, frame_id, v, c):
    q, gyro, acc = v[:4], v[4:7], v[7:]
    cov = {"orientation": c[:9], "angular_velocity": c[9:18], "linear_acceleration": c[18:]}
    m = cdr.ImuCdr(frame_id, cov)
    m.parts[m.stamp] = cdr.stamp_bytes(ns)
    m.parts[m.orientation] = struct.pack("<4d", *q)
    m.parts[m.angular_velocity] = struct.pack("<3d", *gyro)
    m.parts[m.linear_acceleration] = struct.pack("<3d", *acc)
    ours = m.data()
    assert ours == _rosbags_imu(ns, frame_id, q, gyro, acc, cov)
    assert cdr.imu_cdr(ns, frame_id, acc, q, gyro) == _rosbags_imu(ns, frame_id, q, gyro, acc)
    msg = deserialize_message(ours, Imu)
    assert msg.header.frame_id == frame_id and msg.header.stamp == from_ns(ns)
    assert list(msg.orientation_covariance) == cov["orientation"]
    assert [msg.linear_acceleration.x, msg.linear_acceleration.y,
            msg.linear_acceleration.z] == acc
    theirs = serialize_message(msg)
    _assert_rclpy_equal_but_padding(ours, theirs, 4 + 8 + 4 + _utf8(frame_id) + 1 + 8 * 37)
    be = _rosbags_imu(ns, frame_id, q, gyro, acc, cov, little=False)
    d = cdr.decode_imu([ours, theirs, be])
    np.testing.assert_array_equal(d["stamp_ns"], [ns] * 3)
    np.testing.assert_array_equal(d["orientation"], [q] * 3)
    np.testing.assert_array_equal(d["linear_acceleration"], [acc] * 3)
    assert cdr.leading_stamp_ns(ours) == cdr.leading_stamp_ns(be) == ns


@SETTINGS
@given(stamps)
def test_clock_equals_rosbags_and_rclpy(ns):
    c = cdr.ClockCdr()
    c.parts[c.stamp] = cdr.stamp_bytes(ns)
    sec, nanosec = divmod(ns, 10**9)
    ref = TY["rosgraph_msgs/msg/Clock"](clock=TY["builtin_interfaces/msg/Time"](sec=sec,
                                                                               nanosec=nanosec))
    assert c.data() == _rosbags(ref, "rosgraph_msgs/msg/Clock")
    theirs = serialize_message(Clock(clock=from_ns(ns)))
    _assert_rclpy_equal_but_padding(c.data(), theirs, 12)
    assert deserialize_message(c.data(), Clock).clock == from_ns(ns)
    big = _rosbags(ref, "rosgraph_msgs/msg/Clock", little=False)
    assert cdr.leading_stamp(c.data()) == cdr.leading_stamp(big) == (sec, nanosec)


@SETTINGS
@given(text | st.text(max_size=300).filter(lambda s: "\0" not in s))
def test_string_equals_rosbags_and_rclpy(s):
    ours = cdr.string_cdr(s)
    ref = TY["std_msgs/msg/String"](data=s)
    assert ours == _rosbags(ref, "std_msgs/msg/String")
    theirs = serialize_message(String(data=s))
    _assert_rclpy_equal_but_padding(ours, theirs, len(ours))
    for raw in (ours, theirs, _rosbags(ref, "std_msgs/msg/String", little=False)):
        assert cdr.decode_string(raw) == s


# -- what is refused ------------------------------------------------------------------
def _examples():
    js = _rosbags_joint_state(7, "abc", ["fl", "a_long_name", "é"], [1.0, 2.0, 3.0], [],
                              [4.0, 5.0, 6.0])
    imu = cdr.imu_cdr(7, "b_pillar", (0.0, 0.0, 9.81))
    return js, imu, cdr.string_cdr("skyhook_active_c20")


def test_truncated_bytes_are_refused_clearly():
    """Every strict prefix of a JointState, an Imu and a String is refused with MalformedCdr
    saying what is missing, by every decoder (none reads past the end)."""
    js, imu, string = _examples()
    for k in range(len(js)):
        for decode in (cdr.parse_joint_state, cdr.JointStateParser(),
                       lambda r: cdr.decode_joint_state([r], ["fl", "a_long_name", "é"])):
            with pytest.raises(cdr.MalformedCdr, match=CLEAR):
                decode(js[:k])
    for k in range(len(imu)):
        with pytest.raises(cdr.MalformedCdr, match=CLEAR):
            cdr.decode_imu([imu, imu[:k]])
    for k in range(len(string)):
        with pytest.raises(cdr.MalformedCdr, match=CLEAR):
            cdr.decode_string(string[:k])
    for k in range(12):
        with pytest.raises(cdr.MalformedCdr, match="too short"):
            cdr.leading_stamp(js[:k])


def test_malformed_bytes_are_refused():
    js, imu, string = _examples()
    huge = bytearray(cdr.joint_state_cdr(1, names.CORNERS, effort=[1.0] * 4))
    struct.pack_into("<I", huge, 4 + 16, 10**9)  # frame_id "": the name count is at 4 + 16
    with pytest.raises(cdr.MalformedCdr, match="cannot fit"):
        cdr.parse_joint_state(bytes(huge))
    bad_name = bytearray(js)
    bad_name[js.index(b"fl\0")] = 0xFF  # not UTF-8
    with pytest.raises(cdr.MalformedCdr, match="not UTF-8"):
        cdr.parse_joint_state(bytes(bad_name))
    pl_cdr = b"\x00\x03" + imu[2:]  # parameter-list CDR: another layout
    with pytest.raises(cdr.MalformedCdr, match="not plain CDR"):
        cdr.decode_imu([pl_cdr])
    with pytest.raises(cdr.MalformedCdr, match="not plain CDR"):
        cdr.decode_string(b"\x00\x02" + string[2:])
