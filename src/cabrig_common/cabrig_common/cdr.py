"""The CDR byte layouts cabrig writes and reads by hand (no rclpy): the one home of the wire format.

CDR as ROS 2 puts it on the wire and in bags (XCDR1, plain, final types): a 4-byte
encapsulation header (`00 01 00 00` = CDR_LE, `00 00 00 00` = CDR_BE), then the payload, every
primitive aligned to its size relative to the payload start; a string is a uint32 length (with
the NUL) and the bytes (UTF-8); a sequence is a uint32 count and the elements (float64 data
aligned to 8 only when the count is > 0). Layouts here:

* builtin_interfaces/Time (`stamp_bytes`, `leading_stamp_ns`: the stamp every Header-first or
  Time-first message starts with, at byte 4), std_msgs/String (`string_cdr`, `decode_string`);
* encoding by templates (`CdrTemplate`; `JointStateCdr`, `ImuCdr`, `ClockCdr`): a message of
  fixed layout is serialised once into a list of byte strings, and each message replaces only
  the stamp's and the values' strings (`tobytes()` of float64 arrays) and joins them: about
  half what publishing a message object costs rclpy. One-shot `joint_state_cdr`, `imu_cdr`;
* decoding sensor_msgs/JointState one message at a time (`parse_joint_state`, and
  `JointStateParser`: one struct unpack for a message of the previous one's layout) and
  JointState and Imu in columns (`decode_joint_state`, `decode_imu`: a batch of one topic's
  messages of one layout is a 2-D byte array, each field a strided NumPy view).

The bytes equal rosbags' serializer's and rclpy's `serialize_message`'s but for padding (rclpy
leaves padding bytes and up to 8 trailing bytes uninitialised; strict readers such as rosbags
reject a recording with trailing bytes), checked in tests/cabrig_common/test_cdr.py. Bytes that
do not hold the layout raise `MalformedCdr` saying where.
"""

import struct

import numpy as np

HEAD = 4  # the encapsulation header
ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, what this module writes
_LE, _BE = b"\x00\x01", b"\x00\x00"
_STAMP = {"<": struct.Struct("<iI"), ">": struct.Struct(">iI")}
_U32 = {"<": struct.Struct("<I"), ">": struct.Struct(">I")}
JOINT_FIELDS = ("position", "velocity", "effort")


class MalformedCdr(ValueError):
    """Bytes that do not hold the CDR layout asked for."""


class LayoutError(ValueError):
    """JointStates of one topic that do not carry the expected joints or fields."""


def _order(raw) -> str:
    """'<' or '>' from the encapsulation header (plain CDR only)."""
    if raw[:2] == _LE:
        return "<"
    if raw[:2] == _BE:
        return ">"
    raise MalformedCdr(f"not plain CDR (encapsulation {bytes(raw[:4]).hex() or 'missing'})")


# -- builtin_interfaces/Time, std_msgs/String -----------------------------------------
def stamp_bytes(stamp_ns: int) -> bytes:
    """builtin_interfaces/Time of `stamp_ns` as its 8 little-endian CDR bytes."""
    return _STAMP["<"].pack(*divmod(stamp_ns, 1_000_000_000))


def leading_stamp(raw) -> tuple[int, int]:
    """(sec, nanosec) of the Time a message of a Header- or Time-first type starts with. The
    byte order is the encapsulation's low bit (CDR_LE and PL_CDR_LE are odd); MalformedCdr
    for fewer than 12 bytes."""
    if len(raw) < HEAD + 8:
        raise MalformedCdr(f"{len(raw)} bytes, too short for a stamp")
    return _STAMP["<" if raw[1] & 1 else ">"].unpack_from(raw, HEAD)


def leading_stamp_ns(raw) -> int:
    """`leading_stamp` in ns."""
    sec, nanosec = leading_stamp(raw)
    return sec * 1_000_000_000 + nanosec


def string_cdr(s: str) -> bytes:
    """CDR bytes of a std_msgs/String."""
    data = s.encode() + b"\0"
    return ENCAPSULATION + _U32["<"].pack(len(data)) + data


def decode_string(raw) -> str:
    """The data of a std_msgs/String."""
    order = _order(raw)
    p, end = _string_at(raw, HEAD, _U32[order])
    return str(raw[p:end - 1], "utf-8")


def _string_at(raw, pos: int, u32) -> tuple[int, int]:
    """(start, end) of the bytes of the string whose length is at `pos` (aligned)."""
    if pos + 4 > len(raw):
        raise MalformedCdr(f"truncated: {len(raw)} bytes, a string length at byte {pos}")
    (n,) = u32.unpack_from(raw, pos)
    if n < 1 or pos + 4 + n > len(raw):
        raise MalformedCdr(f"string of {n} bytes at byte {pos} out of bounds ({len(raw)} bytes)")
    return pos + 4, pos + 4 + n


# -- encoding: templates ----------------------------------------------------------------
class CdrTemplate:
    """A little-endian message being serialised: `stamp()` and `doubles(n)` reserve the parts
    written per message and return their index in the finished `parts()`."""

    def __init__(self):
        self.buf = bytearray(ENCAPSULATION)
        self._cuts = []  # (offset, size) of the reserved parts

    def _align(self, n: int) -> None:
        self.buf += bytes(-(len(self.buf) - HEAD) % n)

    def _reserve(self, size: int) -> int:
        self._cuts.append((len(self.buf), size))
        self.buf += bytes(size)
        return 2 * len(self._cuts) - 1

    def u32(self, v: int) -> None:
        self._align(4)
        self.buf += _U32["<"].pack(v)

    def string(self, s: str) -> None:
        data = s.encode() + b"\0"
        self.u32(len(data))
        self.buf += data

    def stamp(self) -> int:
        """builtin_interfaces/Time."""
        self._align(4)
        return self._reserve(8)

    def header(self, frame_id: str) -> int:
        """std_msgs/Header; returns its stamp's index."""
        index = self.stamp()
        self.string(frame_id)
        return index

    def doubles(self, n: int) -> int:
        self._align(8)
        return self._reserve(8 * n)

    def double_seq(self, n: int) -> int | None:
        """A float64[] of n values (its length first); the values' index, None when empty."""
        self.u32(n)
        return self.doubles(n) if n else None

    def parts(self) -> list[bytes]:
        """The finished template as byte strings, the reserved parts (zeros) at their indices."""
        out, pos = [], 0
        for off, size in self._cuts:
            out += [bytes(self.buf[pos:off]), bytes(self.buf[off:off + size])]
            pos = off + size
        return out + [bytes(self.buf[pos:])]


class CdrMessage:
    """A message of fixed layout: `parts`, of which each message replaces those at the indices
    its subclass names (`stamp`, values) with bytes of the same size; `data()` joins them and
    checks the size (an array of the wrong length or type would break the layout)."""

    def __init__(self, template: CdrTemplate):
        self.parts = template.parts()
        self.size = len(template.buf)

    def data(self) -> bytes:
        out = b"".join(self.parts)
        if len(out) != self.size:
            raise ValueError(f"{type(self).__name__}: {len(out)} bytes, the layout has "
                             f"{self.size} (values of the wrong length or type)")
        return out


class JointStateCdr(CdrMessage):
    """sensor_msgs/JointState with fixed names; `fields` name the float64[] fields carrying one
    value per joint (part index in `.values[field]`), the others are empty. `counts` ({field:
    n}) gives a field another number of values."""

    def __init__(self, frame_id: str, joint_names, fields, counts=None):
        t = CdrTemplate()
        self.stamp = t.header(frame_id)
        t.u32(len(joint_names))
        for n in joint_names:
            t.string(n)
        counts = {f: len(joint_names) if f in fields else 0 for f in JOINT_FIELDS} | dict(
            counts or {})
        index = {f: t.double_seq(counts[f]) for f in JOINT_FIELDS}
        super().__init__(t)
        self.values = {f: i for f, i in index.items() if i is not None}


class ImuCdr(CdrMessage):
    """sensor_msgs/Imu with a fixed frame id and covariances ({field: 9 values}, None: zeros);
    part indices `orientation` (x y z w), `angular_velocity` and `linear_acceleration`."""

    def __init__(self, frame_id: str, covariance: dict | None = None):
        t = CdrTemplate()
        self.stamp = t.header(frame_id)
        index = {}
        for field, n in (("orientation", 4), ("angular_velocity", 3), ("linear_acceleration", 3)):
            index[field] = t.doubles(n)
            index[field + "_covariance"] = t.doubles(9)
        super().__init__(t)
        if covariance is not None:
            for f in ("orientation", "angular_velocity", "linear_acceleration"):
                cov = np.asarray(covariance[f], dtype="<f8").ravel()
                self.parts[index[f + "_covariance"]] = cov.tobytes()
        self.orientation = index["orientation"]
        self.angular_velocity = index["angular_velocity"]
        self.linear_acceleration = index["linear_acceleration"]


class ClockCdr(CdrMessage):
    """rosgraph_msgs/Clock."""

    def __init__(self):
        t = CdrTemplate()
        self.stamp = t.stamp()
        super().__init__(t)


def _f64(values) -> bytes:
    return np.asarray(values, dtype="<f8").tobytes()


def joint_state_cdr(stamp_ns: int, joints, position=(), velocity=(), effort=(),
                    frame_id: str = "") -> bytes:
    """CDR bytes of one sensor_msgs/JointState."""
    given = dict(zip(JOINT_FIELDS, (position, velocity, effort), strict=True))
    m = JointStateCdr(frame_id, joints, (), {f: len(v) for f, v in given.items()})
    m.parts[m.stamp] = stamp_bytes(stamp_ns)
    for f, i in m.values.items():
        m.parts[i] = _f64(given[f])
    return m.data()


def imu_cdr(stamp_ns: int, frame_id: str, acc, q=(0.0, 0.0, 0.0, 1.0),
            gyro=(0.0, 0.0, 0.0)) -> bytes:
    """CDR bytes of one sensor_msgs/Imu (covariances zero)."""
    m = ImuCdr(frame_id)
    m.parts[m.stamp] = stamp_bytes(stamp_ns)
    m.parts[m.orientation], m.parts[m.angular_velocity] = _f64(q), _f64(gyro)
    m.parts[m.linear_acceleration] = _f64(acc)
    return m.data()


# -- decoding sensor_msgs/JointState ----------------------------------------------------
def _joint_state_layout(raw, order: str):
    """(names, [(count offset, data offset, n)] for position, velocity, effort) of one
    JointState, offsets from the start of `raw`; MalformedCdr where it breaks."""
    u32, size = _U32[order], len(raw)

    def count_at(p: int, what: str) -> tuple[int, int]:  # aligned offset and the uint32 there
        p += -(p - HEAD) % 4
        if p + 4 > size:
            raise MalformedCdr(f"JointState truncated: {size} bytes, {what} at byte {p}")
        return p, u32.unpack_from(raw, p)[0]

    _, end = _string_at(raw, HEAD + 8, u32)  # header.frame_id
    p, count = count_at(end, "the name count")
    if 5 * count > size - p:
        raise MalformedCdr(f"JointState: {count} names cannot fit in {size} bytes")
    names, p = [], p + 4
    for _ in range(count):
        p += -(p - HEAD) % 4
        start, p = _string_at(raw, p, u32)
        try:
            names.append(str(raw[start:p - 1], "utf-8"))
        except UnicodeDecodeError as exc:
            raise MalformedCdr(f"JointState: joint name at byte {start} is not UTF-8") from exc
    fields = []
    for f in JOINT_FIELDS:
        at, n = count_at(p, f"the {f} count")
        p = at + 4
        if n:
            p += -(p - HEAD) % 8
            if p + 8 * n > size:
                raise MalformedCdr(f"JointState truncated: {size} bytes, {f} holds {n} values "
                                   f"from byte {p}")
        fields.append((at, p, n))
        p += 8 * n
    return tuple(names), fields


class JointStateData:
    """The fields of a received JointState: stamp_ns, name, position, velocity, effort (tuples
    of str and of float)."""

    __slots__ = ("stamp_ns", "name", "position", "velocity", "effort")


class _Layout:
    """Where a little-endian JointState's parts lie, for reading the next message of that
    layout: size, the head (frame id, names, position count: raw[12:head_end]), `lengths` (a
    Struct of the later counts, and their values) and `values` (a Struct of stamp and values;
    `slices` cut position, velocity and effort out of its result)."""

    __slots__ = ("size", "head_end", "head", "lengths", "length_values", "values", "slices",
                 "names")

    def __init__(self, raw, names: tuple, fields: list):
        self.size, self.names = len(raw), names
        self.head_end = fields[0][0] + 4
        self.head = raw[HEAD + 8:self.head_end]
        fmt, pos = "<", 0
        for at, _, _ in fields[1:]:
            fmt, pos = fmt + f"{at - pos}xI", at + 4
        self.lengths = struct.Struct(fmt)
        self.length_values = tuple(n for _, _, n in fields[1:])
        fmt, pos, i, slices = "<4xiI", HEAD + 8, 2, []
        for _, off, n in fields:
            if n:
                fmt, pos = fmt + f"{off - pos}x{n}d", off + 8 * n
            slices.append(slice(i, i + n))
            i += n
        self.values = struct.Struct(fmt)
        self.slices = tuple(slices)

    def read(self, raw) -> JointStateData:
        v = self.values.unpack_from(raw)
        out = JointStateData()
        out.stamp_ns = v[0] * 1_000_000_000 + v[1]
        out.name = self.names
        pos, vel, eff = self.slices
        out.position, out.velocity, out.effort = v[pos], v[vel], v[eff]
        return out


def _little_layout(raw) -> _Layout:
    if raw[:2] != _LE:
        raise MalformedCdr(f"not little-endian CDR (encapsulation {bytes(raw[:2]).hex()})")
    return _Layout(raw, *_joint_state_layout(raw, "<"))


def parse_joint_state(raw) -> JointStateData:
    """Decode a little-endian (as Fast DDS sends it) sensor_msgs/JointState; MalformedCdr for
    anything else (big-endian, truncated, bad strings)."""
    return _little_layout(raw).read(raw)


class JointStateParser:
    """parse_joint_state for one stream: a message with the layout of the previous one (same
    size, frame id, names and counts, so only stamp and values differ) is read with one struct
    unpack, without decoding the strings again; any other goes through the layout walk."""

    def __init__(self):
        self._layout = None

    def __call__(self, raw) -> JointStateData:
        lay = self._layout
        if (lay is None or len(raw) != lay.size or raw[:2] != _LE
                or raw[HEAD + 8:lay.head_end] != lay.head
                or lay.lengths.unpack_from(raw) != lay.length_values):
            lay = self._layout = _little_layout(raw)
        return lay.read(raw)


# -- decoding in columns (Imu, JointState) ----------------------------------------------
def _groups(raws) -> list:
    """Indices of `raws` grouped by size, byte order and frame-id length, in first-seen order."""
    groups: dict = {}
    for i, raw in enumerate(raws):
        groups.setdefault((len(raw), raw[:2], raw[HEAD + 8:HEAD + 12]), []).append(i)
    return list(groups.values())


def _rows(raws, idx) -> np.ndarray:
    return np.frombuffer(b"".join(raws[i] for i in idx), dtype=np.uint8).reshape(len(idx), -1)


def _stamps(rows: np.ndarray, order: str) -> np.ndarray:
    sec = rows[:, HEAD:HEAD + 4].copy().view(order + "i4")[:, 0].astype(np.int64)
    nsec = rows[:, HEAD + 4:HEAD + 8].copy().view(order + "u4")[:, 0].astype(np.int64)
    return sec * 1_000_000_000 + nsec


def _f64_columns(rows: np.ndarray, offset: int, count: int, order: str) -> np.ndarray:
    data = rows[:, offset:offset + 8 * count].copy()
    return data.view(order + "f8").astype(float, copy=False)


_IMU_AFTER_HEADER = 8 * (4 + 9 + 3 + 9 + 3 + 9)  # orientation, angular velocity, acceleration


def decode_imu(raws: list) -> dict:
    """stamp_ns (n,), orientation (n, 4) as x, y, z, w, linear_acceleration (n, 3)."""
    n = len(raws)
    out = {"stamp_ns": np.empty(n, np.int64), "orientation": np.empty((n, 4)),
           "linear_acceleration": np.empty((n, 3))}
    for idx in _groups(raws):
        first = raws[idx[0]]
        order = _order(first)
        _, end = _string_at(first, HEAD + 8, _U32[order])
        p = end + (-(end - HEAD) % 8)
        if p + _IMU_AFTER_HEADER > len(first):
            raise MalformedCdr(f"Imu truncated: {len(first)} bytes, needs "
                               f"{p + _IMU_AFTER_HEADER} (message {idx[0]})")
        rows = _rows(raws, idx)
        out["stamp_ns"][idx] = _stamps(rows, order)
        out["orientation"][idx] = _f64_columns(rows, p, 4, order)
        out["linear_acceleration"][idx] = _f64_columns(rows, p + 8 * (4 + 9 + 3 + 9), 3, order)
    return out


def decode_joint_state(raws: list, names, fields=JOINT_FIELDS) -> dict:
    """stamp_ns (n,) and each requested field as (n, len(names)) ordered like `names`.

    Every message must carry exactly `names` (any order) and one value per name in each
    requested field; otherwise LayoutError says which message and what is wrong.
    """
    names = list(names)
    n = len(raws)
    out = {"stamp_ns": np.empty(n, np.int64), **{f: np.empty((n, len(names))) for f in fields}}
    for idx in _groups(raws):
        idx = np.asarray(idx)
        while idx.size:  # the messages of the first one's layout, then those left
            idx = _joint_columns(raws, idx, names, fields, out)
    return out


def _joint_columns(raws, idx, names, fields, out) -> np.ndarray:
    """Decode those of messages `idx` (same size) that have the first one's layout; returns
    the indices of the others."""
    first = raws[idx[0]]
    order = _order(first)
    got, layout = _joint_state_layout(first, order)
    got = list(got)
    if sorted(got) != sorted(names) or len(set(got)) != len(got):
        raise LayoutError(f"message {idx[0]}: joint names {got} are not {names}")
    layout = dict(zip(JOINT_FIELDS, layout, strict=True))
    for f in fields:
        if layout[f][2] != len(got):
            raise LayoutError(f"message {idx[0]}: {f} has {layout[f][2]} values for "
                              f"{len(got)} names")
    rows = _rows(raws, idx)
    region = slice(HEAD + 8, layout["position"][0] + 4)  # frame_id, names, the position count
    same = np.all(rows[:, region] == rows[0, region], axis=1)
    for at, _, _ in layout.values():
        same &= np.all(rows[:, at:at + 4] == rows[0, at:at + 4], axis=1)
    pick = [got.index(nm) for nm in names]
    out["stamp_ns"][idx[same]] = _stamps(rows[same], order)
    for f in fields:
        _, off, k = layout[f]
        out[f][idx[same]] = _f64_columns(rows[same], off, k, order)[:, pick]
    return idx[~same]
