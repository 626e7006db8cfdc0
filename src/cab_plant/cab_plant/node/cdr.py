"""Outgoing messages of plant_node as CDR byte templates, published raw; incoming JointStates.

Publishing a message object costs rclpy a Python-to-C conversion per field (about 20-30 us per
message here); publishing its serialized bytes (`Publisher.publish(bytes)`) about half. The
plant's messages have a fixed layout (fixed joint names and frame ids), so each is serialized
once into a template (plain little-endian CDR, XCDR1, as Fast DDS puts it on the wire), kept
as a list of byte strings; each step replaces only the stamp's and the values' strings (the
`tobytes()` of the model's float64 arrays, cheaper than writing into NumPy views) and joins
them. `rclpy.serialization.serialize_message` is not used for the templates: it appends
padding that strict readers (rosbags) reject in a recording.
"""

import struct

import numpy as np

_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec


class CdrTemplate:
    """A serialized message being written: alignment is relative to the end of the 4-byte
    encapsulation header, as in CDR. `stamp()` and `doubles(n)` reserve the parts written per
    message and return their index in the finished `parts`."""

    def __init__(self):
        self.buf = bytearray(_ENCAPSULATION)
        self._cuts = []  # (offset, size) of the reserved parts

    def _align(self, n: int) -> None:
        self.buf += bytes(-(len(self.buf) - 4) % n)

    def _reserve(self, size: int) -> int:
        self._cuts.append((len(self.buf), size))
        self.buf += bytes(size)
        return 2 * len(self._cuts) - 1

    def u32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<I", v)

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
    """A message of fixed layout: `parts`, of which the step replaces those at the indices its
    subclass names (`stamp`, values) with bytes of the same size; `data()` joins them and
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


def stamp_bytes(stamp_ns: int) -> bytes:
    """builtin_interfaces/Time of `stamp_ns` as its 8 CDR bytes (the stamp part)."""
    return _STAMP.pack(*divmod(stamp_ns, 1_000_000_000))


class JointStateCdr(CdrMessage):
    """sensor_msgs/JointState with fixed names; `fields` name the float64[] fields carrying one
    value per joint (part index in `.values[field]`), the others are empty."""

    def __init__(self, frame_id: str, joint_names, fields):
        t = CdrTemplate()
        self.stamp = t.header(frame_id)
        t.u32(len(joint_names))
        for n in joint_names:
            t.string(n)
        index = {f: t.double_seq(len(joint_names) if f in fields else 0)
                 for f in ("position", "velocity", "effort")}
        super().__init__(t)
        self.values = {f: i for f, i in index.items() if i is not None}


class ImuCdr(CdrMessage):
    """sensor_msgs/Imu with a fixed frame id and covariances; part indices `orientation`
    (x y z w), `angular_velocity` and `linear_acceleration`."""

    def __init__(self, frame_id: str, covariance: dict):
        t = CdrTemplate()
        self.stamp = t.header(frame_id)
        index = {}
        for field, n in (("orientation", 4), ("angular_velocity", 3), ("linear_acceleration", 3)):
            index[field] = t.doubles(n)
            index[field + "_covariance"] = t.doubles(9)
        super().__init__(t)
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


class MalformedCdr(ValueError):
    """Bytes that are not a little-endian CDR JointState."""


class JointStateData:
    """The fields of a received JointState: stamp_ns, name, position, velocity, effort (tuples
    of str and of float)."""

    __slots__ = ("stamp_ns", "name", "position", "velocity", "effort")


_U32 = struct.Struct("<I")
_FIELDS = ("position", "velocity", "effort")


class _Layout:
    """Where a JointState's parts lie, for reading the next message of that layout: size, the
    head (frame id, names, position length: raw[12:head_end]), `lengths` (a Struct of the later
    sequence lengths, and their values) and `values` (a Struct of stamp and values; `slices`
    cut position, velocity and effort out of its result)."""

    __slots__ = ("size", "head_end", "head", "lengths", "length_values", "values", "slices",
                 "names")

    def __init__(self, raw: bytes, head_end: int, later: list, fields: list, names: tuple):
        self.size, self.head_end, self.head = len(raw), head_end, raw[12:head_end]
        self.names = names
        fmt, pos = "<", 0
        for off, _ in later:
            fmt, pos = fmt + f"{off - pos}xI", off + 4
        self.lengths = struct.Struct(fmt)
        self.length_values = tuple(n for _, n in later)
        fmt, pos, i, slices = "<4xiI", 12, 2, []
        for off, n in fields:
            if n:
                fmt, pos = fmt + f"{off - pos}x{n}d", off + 8 * n
            slices.append(slice(i, i + n))
            i += n
        self.values = struct.Struct(fmt)
        self.slices = tuple(slices)


def parse_joint_state(raw: bytes) -> JointStateData:
    """Decode a serialized sensor_msgs/JointState (little-endian CDR, as Fast DDS sends it);
    MalformedCdr for anything else (big-endian, truncated, bad strings)."""
    return _decode(raw)[0]


def _decode(raw: bytes) -> tuple[JointStateData, _Layout]:
    """parse_joint_state, and the message's layout for JointStateParser."""
    if raw[:2] != b"\x00\x01":
        raise MalformedCdr(f"not little-endian CDR (encapsulation {raw[:2].hex()})")
    body = memoryview(raw)[4:]
    try:
        sec, nanosec = _STAMP.unpack_from(body, 0)
        pos = 12 + _U32.unpack_from(body, 8)[0]  # skip frame_id
        pos += -pos % 4
        (count,) = _U32.unpack_from(body, pos)
        pos += 4
        names = []
        for _ in range(count):
            pos += -pos % 4
            (n,) = _U32.unpack_from(body, pos)
            if n < 1 or pos + 4 + n > len(body):
                raise MalformedCdr("string out of bounds")
            names.append(str(body[pos + 4:pos + 3 + n], "utf-8"))
            pos += 4 + n
        out = JointStateData()
        lengths, values = [], []
        for field in _FIELDS:
            pos += -pos % 4
            (n,) = _U32.unpack_from(body, pos)
            lengths.append((4 + pos, n))
            pos += 4
            if n:
                pos += -pos % 8
            setattr(out, field, struct.unpack_from(f"<{n}d", body, pos))
            values.append((4 + pos, n))
            pos += 8 * n
    except (struct.error, ValueError, UnicodeDecodeError) as exc:
        raise MalformedCdr(f"not a JointState: {exc}") from exc
    out.stamp_ns = sec * 1_000_000_000 + nanosec
    out.name = tuple(names)
    head_end = lengths[0][0] + 4  # frame id, names and the position length
    return out, _Layout(raw, head_end, lengths[1:], values, out.name)


class JointStateParser:
    """parse_joint_state for one stream: a message with the layout of the previous one (same
    size, frame id, names and sequence lengths, so only stamp and values differ) is read with
    one struct unpack, without decoding the strings again; any other goes through
    parse_joint_state."""

    def __init__(self):
        self._layout = None

    def __call__(self, raw: bytes) -> JointStateData:
        lay = self._layout
        if (lay is not None and len(raw) == lay.size and raw[:2] == b"\x00\x01"
                and raw[12:lay.head_end] == lay.head
                and lay.lengths.unpack_from(raw) == lay.length_values):
            v = lay.values.unpack_from(raw)
            out = JointStateData()
            out.stamp_ns = v[0] * 1_000_000_000 + v[1]
            out.name = lay.names
            pos, vel, eff = lay.slices
            out.position, out.velocity, out.effort = v[pos], v[vel], v[eff]
            return out
        out, self._layout = _decode(raw)
        return out
