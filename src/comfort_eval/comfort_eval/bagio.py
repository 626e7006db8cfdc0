"""rosbag2 bags with MCAP storage: write, read, repair (pure Python, no rclpy).

A bag is a directory `DIR/` holding `metadata.yaml` (rosbag2 version 9, as Jazzy's rosbag2
writes it) and `DIR/<name>.mcap` (profile `ros2`, schemas `ros2msg`, channels `cdr` with the
channel metadata `offered_qos_profiles` and `topic_type_hash`, messages stored as CDR bytes).
Such bags open in `ros2 bag`, rosbags, the mcap libraries, Foxglove and PlotJuggler.

Writing::

    with BagWriter("bags/run1") as bag:            # the directory must not exist or be empty
        bag.add_topic("/cab/suspension/state", "sensor_msgs/msg/JointState",
                      qos_profiles=[qos_dict(reliability="reliable", depth=200)],
                      type_hash="RIHS01_...")          # default: rosbags' Jazzy hash of the type
        bag.write("/cab/suspension/state", log_time_ns, cdr_bytes)      # bytes as received
        bag.write_message("/cab/suspension/state", log_time_ns, msg)    # rosbags or rclpy msg

`write_message` serialises with rosbags (`serialize(msg, msgtype)`): rclpy's
`serialize_message` can append trailing bytes that strict readers reject. The MCAP data is
written in chunks of at most `chunk_span_ns` of log time (1 s) or `chunk_bytes` (1 MiB),
zstd-compressed with a CRC, each chunk flushed to the OS as soon as it is complete, so that a
killed writer leaves a file readable up to its last complete chunk. `close()` writes the MCAP
summary (schemas, channels, chunk indexes, statistics), the `rosbag2` metadata record and then
`metadata.yaml`.

Reading::

    bag = BagReader("bags/run1")
    bag.topics            # {topic: type}
    bag.message_count     # int, all topics
    bag.counts            # {topic: message count}
    bag.duration          # s, last - first log time
    bag.start_ns, bag.end_ns
    bag.qos_profiles(topic), bag.type_hash(topic)
    for topic, log_time_ns, msg in bag.messages(topics=None):   # log-time order
        msg.header.stamp.sec, msg.name, msg.effort, msg.linear_acceleration.x

Messages are deserialised with rosbags' Jazzy typestore (types not in it are registered from
the bag's own schemas). They are streamed chunk by chunk: memory stays bounded for long bags.
`messages(raw=True)` yields the CDR bytes instead. Every problem raises `BagError` naming the
file and the problem; a bag whose writer was killed says "truncated, run `comfort_eval repair
DIR`".

Repairing: `repair(DIR)` rebuilds a bag whose writer died: it keeps every intact chunk (CRC
checked), rewrites the MCAP with a summary, writes `metadata.yaml`, and returns a
`RepairReport` of what was recovered and what was lost: the damaged tail, and the steps the
recorder had acknowledged (`PROGRESS_FILE`, written by bag_recorder_node with every progress
it publishes) but that are not in the recovered data, in steps and seconds, plus the plant's
step count where its diagnostics in the bag name it. A killed recorder loses at most its open
chunk: <= CHUNK_BYTES (1 MiB) of messages, handed to the writer within the last `flush_after`
(1 s wall) - in lockstep at 6x real time up to ~6 s of sim time, fewer when the chunk fills.
"""

from __future__ import annotations

import heapq
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Header, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

ROSBAG2_VERSION = 9
ROS_DISTRO = "jazzy"
MCAP_PROFILE = "ros2"
LIBRARY = "cabrig comfort_eval.bagio"
METADATA_FILE = "metadata.yaml"
CHUNK_SPAN_NS = 1_000_000_000  # ns of log time per MCAP chunk at most
CHUNK_BYTES = 1 << 20  # uncompressed bytes per MCAP chunk at most
PROGRESS_FILE = "recorder_progress"  # the recorder's newest acknowledged progress (ns, text)
PROGRESS_WIDTH = 21  # bytes: 20 digits and a newline, rewritten in place
STATE_TOPIC = "/cab/suspension/state"
DIAGNOSTICS_TOPIC = "/diagnostics"
STEP_NS = 2_500_000  # the plant step (cabrig_common.names.DT_NS)


class ProgressFile:
    """The recorder's acknowledged progress beside the bag: one number, rewritten in place
    (pwrite, no fsync: it survives the recorder's SIGKILL, not a power loss)."""

    def __init__(self, bag_dir):
        self._fd = os.open(Path(bag_dir) / PROGRESS_FILE, os.O_WRONLY | os.O_CREAT, 0o644)

    def write(self, progress_ns: int) -> None:
        os.pwrite(self._fd, b"%020d\n" % progress_ns, 0)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def read_progress(bag_dir) -> int | None:
    """The acknowledged progress (ns) a recorder left in `bag_dir`, or None."""
    try:
        text = (Path(bag_dir) / PROGRESS_FILE).read_bytes()[:PROGRESS_WIDTH]
        return int(text)
    except (OSError, ValueError):
        return None
_MCAP_MAGIC = b"\x89MCAP0\r\n"
_TRUNCATED = "truncated (no MCAP footer: the writer was killed?)"
_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # rosbag2's "infinite" duration

_TYPESTORE = None


class BagError(Exception):
    """A bag cannot be written or read; the message names the file and the problem."""


def typestore():
    """rosbags' ROS 2 Jazzy typestore (shared; types from bag schemas are added to it)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def qos_dict(
    history: str = "unknown",
    depth: int = 0,
    reliability: str = "reliable",
    durability: str = "volatile",
    liveliness: str = "automatic",
    deadline: dict | None = None,
    lifespan: dict | None = None,
    liveliness_lease_duration: dict | None = None,
    avoid_ros_namespace_conventions: bool = False,
) -> dict:
    """One offered QoS profile as rosbag2 (metadata version 9) writes it.

    Policies are lower-case names (`keep_last`, `reliable`, `transient_local`, ...);
    durations are `{"sec", "nsec"}`, infinite by default. A publisher's discovered QoS has
    history `unknown` and depth 0 (DDS does not announce them).
    """
    return {
        "history": history,
        "depth": int(depth),
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(deadline or _INFINITE),
        "lifespan": dict(lifespan or _INFINITE),
        "liveliness": liveliness,
        "liveliness_lease_duration": dict(liveliness_lease_duration or _INFINITE),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def ros_type_name(msg) -> str:
    """`pkg/msg/Type` of a rosbags or rclpy message object."""
    name = getattr(msg, "__msgtype__", None)
    if name:
        return name
    cls = type(msg)
    parts = cls.__module__.split(".")
    if len(parts) >= 2 and parts[1] in ("msg", "srv", "action"):
        return f"{parts[0]}/{parts[1]}/{cls.__name__}"
    raise BagError(f"{cls.__module__}.{cls.__name__} is not a ROS message")


def to_rosbags(msg, msgtype: str | None = None):
    """The rosbags message equal to `msg`: an rclpy message, or a rosbags one whose numeric
    sequences may be plain lists (rosbags' serializer needs numpy arrays)."""
    import numpy as np

    msgtype = msgtype or ros_type_name(msg)
    store = typestore()
    if msgtype not in store.types:
        raise BagError(f"unknown message type {msgtype!r} (not in rosbags' Jazzy typestore)")
    _, fields = store.fielddefs[msgtype]
    values = {}
    for fname, (kind, detail) in fields:
        value = getattr(msg, fname)
        kind = int(kind)
        if kind == 2:  # nested message
            values[fname] = to_rosbags(value, detail)
        elif kind in (3, 4):  # array or sequence
            (sub_kind, sub_detail), _ = detail
            if int(sub_kind) == 2:
                values[fname] = [to_rosbags(v, sub_detail) for v in value]
            elif sub_detail[0] == "string":
                values[fname] = [str(v) for v in value]
            else:
                values[fname] = np.asarray(value, dtype=_numpy_type(sub_detail[0]))
        else:
            values[fname] = value
    return store.types[msgtype](**values)


def _numpy_type(base: str) -> str:
    return {
        "float32": "float32",
        "float64": "float64",
        "bool": "bool",
        "byte": "uint8",
        "char": "uint8",
        "octet": "uint8",
    }.get(base, base)


def serialize(msg, msgtype: str | None = None) -> bytes:
    """CDR bytes of a rosbags or rclpy message (serialised by rosbags: no trailing bytes)."""
    msgtype = msgtype or ros_type_name(msg)
    return bytes(typestore().serialize_cdr(to_rosbags(msg, msgtype), msgtype))


@dataclass
class _Topic:
    name: str
    type: str
    channel_id: int
    qos_profiles: list
    type_hash: str
    count: int = 0


class BagWriter:
    """Writes one rosbag2 bag (MCAP storage, metadata version 9) into the directory `path`.

    `path` must not exist or be an empty directory. `custom_data` (str -> str) goes to
    metadata.yaml. Use as a context manager or call `close()`.
    """

    def __init__(
        self,
        path,
        *,
        custom_data: dict | None = None,
        chunk_span_ns: int = CHUNK_SPAN_NS,
        chunk_bytes: int = CHUNK_BYTES,
        compression: str = "zstd",
    ):
        self.path = Path(path)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagError(f"{self.path}: exists and is not an empty directory; not overwriting")
        if compression not in ("zstd", "lz4", ""):
            raise BagError(f"compression {compression!r}; valid: zstd, lz4, '' (none)")
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.chunk_span_ns = int(chunk_span_ns)
        self.chunk_bytes = int(chunk_bytes)
        self.path.mkdir(parents=True, exist_ok=True)
        self.mcap_path = self.path / f"{self.path.name}_0.mcap"
        self._file = open(self.mcap_path, "wb")
        self._writer = Writer(
            self._file,
            chunk_size=1 << 62,  # chunks are closed here, by time span and size
            compression={
                "zstd": CompressionType.ZSTD,
                "lz4": CompressionType.LZ4,
                "": CompressionType.NONE,
            }[compression],
        )
        self._writer.start(profile=MCAP_PROFILE, library=LIBRARY)
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._chunk_start = None
        self._chunk_bytes = 0
        self.start_ns = None
        self.end_ns = None
        self.bytes_written = 0
        self.closed = False

    # -- topics -----------------------------------------------------------------------
    def add_topic(self, name: str, type: str, qos_profiles=None, type_hash: str | None = None):
        """Declare a topic of ROS type `type` (`pkg/msg/Type`) before writing to it.

        `qos_profiles`: the publishers' offered QoS, a list of `qos_dict(...)` (default: one
        reliable volatile profile). `type_hash`: RIHS01 of the wire type (default: rosbags'
        Jazzy hash). A topic added twice with the same type is ignored.
        """
        self._check_open()
        if name in self._topics:
            if self._topics[name].type != type:
                raise BagError(
                    f"{self.path}: topic {name} already added as "
                    f"{self._topics[name].type}, not {type}"
                )
            return
        store = typestore()
        if type not in store.types:
            raise BagError(f"{self.path}: unknown message type {type!r} for topic {name}")
        if type not in self._schemas:
            msgdef, _ = store.generate_msgdef(type, ros_version=2)
            self._schemas[type] = self._writer.register_schema(
                name=type, encoding="ros2msg", data=msgdef.encode()
            )
        qos_profiles = list(qos_profiles) if qos_profiles is not None else [qos_dict()]
        type_hash = type_hash or store.hash_rihs01(type)
        channel_id = self._writer.register_channel(
            topic=name,
            message_encoding="cdr",
            schema_id=self._schemas[type],
            metadata={
                "offered_qos_profiles": _dump_yaml(qos_profiles),
                "topic_type_hash": type_hash,
            },
        )
        self._topics[name] = _Topic(name, type, channel_id, qos_profiles, type_hash)

    @property
    def topics(self) -> dict:
        """{topic: type} of the topics added."""
        return {t.name: t.type for t in self._topics.values()}

    @property
    def counts(self) -> dict:
        """{topic: messages written}."""
        return {t.name: t.count for t in self._topics.values()}

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    # -- messages ---------------------------------------------------------------------
    def write(self, topic: str, log_time_ns: int, cdr: bytes, publish_time_ns: int | None = None):
        """Store the CDR bytes `cdr` of one message of `topic` at `log_time_ns` (int ns)."""
        t = self._topics.get(topic)
        if t is None:
            self._check_open()
            raise BagError(f"{self.path}: topic {topic} was not added (add_topic first)")
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise BagError(f"{self.path}: negative log time {log_time_ns} ns on {topic}")
        if self._chunk_start is None:
            self._chunk_start = log_time_ns
        elif (
            abs(log_time_ns - self._chunk_start) >= self.chunk_span_ns
            or self._chunk_bytes >= self.chunk_bytes
        ):
            self.flush()
            self._chunk_start = log_time_ns
        self._writer.add_message(
            channel_id=t.channel_id,
            log_time=log_time_ns,
            data=cdr,
            publish_time=log_time_ns if publish_time_ns is None else int(publish_time_ns),
            sequence=t.count,
        )
        t.count += 1
        size = len(cdr)
        self._chunk_bytes += size + 31
        self.bytes_written += size
        if self.start_ns is None or log_time_ns < self.start_ns:
            self.start_ns = log_time_ns
        if self.end_ns is None or log_time_ns > self.end_ns:
            self.end_ns = log_time_ns

    def write_message(self, topic: str, log_time_ns: int, msg):
        """Serialise a rosbags or rclpy message (with rosbags) and `write` it."""
        t = self._topics.get(topic)
        msgtype = t.type if t else ros_type_name(msg)
        self.write(topic, log_time_ns, serialize(msg, msgtype))

    def flush(self):
        """Complete the open chunk and hand it to the OS (it survives a SIGKILL then)."""
        self._check_open()
        if self._chunk_bytes:
            self._writer.flush()
            self._file.flush()
        self._chunk_start = None
        self._chunk_bytes = 0

    @property
    def pending_bytes(self) -> int:
        """Bytes of messages in the open (not yet flushed) chunk."""
        return self._chunk_bytes

    # -- closing ----------------------------------------------------------------------
    def metadata(self) -> dict:
        """The metadata.yaml content for what has been written so far."""
        return _metadata(
            self.mcap_path.name,
            [(t.name, t.type, t.qos_profiles, t.type_hash, t.count) for t in self._topics.values()],
            self.start_ns,
            self.end_ns,
            self.custom_data,
        )

    def close(self):
        """Write the MCAP summary, close the file, write metadata.yaml. Idempotent."""
        if self.closed:
            return
        self.flush()
        info = self.metadata()
        self._writer.add_metadata(
            "rosbag2", {"serialized_metadata": _dump_yaml(info["rosbag2_bagfile_information"])}
        )
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self.closed = True
        _write_metadata(self.path, info)

    def _check_open(self):
        if self.closed:
            raise BagError(f"{self.path}: bag already closed")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _dump_yaml(data) -> str:
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False).strip()


def _metadata(file_name, topics, start_ns, end_ns, custom_data) -> dict:
    """rosbag2 Jazzy metadata.yaml (version 9); topics: (name, type, qos, hash, count)."""
    start = start_ns or 0
    duration = (end_ns - start_ns) if start_ns is not None else 0
    count = sum(t[4] for t in topics)
    return {
        "rosbag2_bagfile_information": {
            "version": ROSBAG2_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": name,
                        "type": type_,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": list(qos),
                        "type_description_hash": type_hash,
                    },
                    "message_count": n,
                }
                for name, type_, qos, type_hash, n in topics
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [file_name],
            "files": [
                {
                    "path": file_name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": count,
                }
            ],
            "custom_data": dict(custom_data) or None,
            "ros_distro": ROS_DISTRO,
        }
    }


def _write_metadata(path: Path, info: dict):
    tmp = path / (METADATA_FILE + ".tmp")
    tmp.write_text(yaml.safe_dump(info, default_flow_style=False, sort_keys=False))
    os.replace(tmp, path / METADATA_FILE)


# ======================================================================================
class BagReader:
    """Reads a rosbag2 bag with MCAP storage (see the module docstring)."""

    def __init__(self, path):
        self.path = Path(path)
        repair_hint = f"run `comfort_eval repair {self.path}`"
        if not self.path.exists():
            raise BagError(f"{self.path}: no such bag directory")
        if self.path.is_file():
            raise BagError(
                f"{self.path}: is a file; a bag is the directory holding "
                f"{METADATA_FILE} and the .mcap"
            )
        meta_path = self.path / METADATA_FILE
        if not meta_path.exists():
            hint = repair_hint if any(self.path.glob("*.mcap")) else "not a bag"
            raise BagError(f"{meta_path}: missing (the recording was not closed properly?); {hint}")
        try:
            info = yaml.safe_load(meta_path.read_text())["rosbag2_bagfile_information"]
            files = info["relative_file_paths"]
            storage = info["storage_identifier"]
        except Exception as exc:  # malformed YAML or missing keys
            raise BagError(f"{meta_path}: not rosbag2 metadata ({exc!r})") from None
        if storage != "mcap":
            raise BagError(f"{meta_path}: storage {storage!r}; only mcap bags are supported")
        if info.get("compression_mode"):
            raise BagError(
                f"{meta_path}: file compression {info.get('compression_format')!r} "
                "is not supported (MCAP chunk compression is)"
            )
        if len(files) != 1:
            raise BagError(f"{meta_path}: {len(files)} storage files; split bags are not supported")
        self.mcap_path = self.path / files[0]
        if not self.mcap_path.exists():
            raise BagError(f"{self.mcap_path}: missing (listed in {meta_path})")
        self.metadata = info
        self._summary = _read_summary(self.mcap_path, repair_hint)
        s = self._summary
        if s.statistics is None or s.statistics.message_count == 0:
            raise BagError(f"{self.mcap_path}: empty bag (no messages)")
        self._channels = s.channels
        self._schemas = s.schemas
        counts = s.statistics.channel_message_counts
        self.topics = {}
        self.counts = {}
        for cid, ch in sorted(s.channels.items()):
            schema = s.schemas.get(ch.schema_id)
            if ch.message_encoding != "cdr" or schema is None:
                raise BagError(f"{self.mcap_path}: topic {ch.topic} is not a ROS 2 CDR channel")
            self.topics[ch.topic] = schema.name
            self.counts[ch.topic] = self.counts.get(ch.topic, 0) + counts.get(cid, 0)
        self.message_count = s.statistics.message_count
        self.start_ns = s.statistics.message_start_time
        self.end_ns = s.statistics.message_end_time
        self.duration = (self.end_ns - self.start_ns) * 1e-9
        self._registered = False

    def qos_profiles(self, topic: str) -> list:
        """The offered QoS profiles recorded for `topic` (list of dicts, rosbag2 v9 form)."""
        return yaml.safe_load(self._channel(topic).metadata.get("offered_qos_profiles", "[]"))

    def type_hash(self, topic: str) -> str:
        """RIHS01 type hash recorded for `topic` ('' if none)."""
        return self._channel(topic).metadata.get("topic_type_hash", "")

    def _channel(self, topic):
        for ch in self._channels.values():
            if ch.topic == topic:
                return ch
        raise BagError(f"{self.path}: no topic {topic} (topics: {', '.join(self.topics)})")

    def _register_types(self):
        store = typestore()
        for schema in self._schemas.values():
            if schema.name not in store.types and schema.encoding == "ros2msg":
                store.register(_types_from_schema(schema))
        self._registered = True

    def messages(self, topics=None, raw: bool = False):
        """Iterate `(topic, log_time_ns, msg)` in log-time order, chunk by chunk.

        `topics`: iterable of topic names (None = all); unknown names raise BagError.
        `raw=True` yields the CDR bytes instead of deserialised rosbags messages.
        """
        if topics is not None:
            topics = list(topics)
            unknown = [t for t in topics if t not in self.topics]
            if unknown:
                raise BagError(
                    f"{self.path}: no topic {', '.join(unknown)} (topics: {', '.join(self.topics)})"
                )
        if not raw and not self._registered:
            self._register_types()
        store = typestore()
        types = {cid: self._schemas[ch.schema_id].name for cid, ch in self._channels.items()}
        for topic, cid, log_time, data in self._raw(topics):
            if raw:
                yield topic, log_time, data
                continue
            try:
                msg = store.deserialize_cdr(data, types[cid])
            except Exception as exc:
                raise BagError(
                    f"{self.mcap_path}: message on {topic} at {log_time} ns does not "
                    f"deserialise as {types[cid]} ({exc})"
                ) from None
            yield topic, log_time, msg

    def _raw(self, topics):
        """(topic, channel id, log time, CDR bytes) in log-time order (file order on ties).

        Chunks are read one at a time in order of their first log time; a message is yielded
        once no chunk still to be read can hold an earlier one, so at most the chunks that
        overlap in time are in memory.
        """
        wanted = {
            cid: ch.topic
            for cid, ch in self._channels.items()
            if topics is None or ch.topic in topics
        }
        chunks = sorted(
            (
                c
                for c in self._summary.chunk_indexes
                if any(cid in wanted for cid in c.message_index_offsets)
                or not c.message_index_offsets
            ),
            key=lambda c: (c.message_start_time, c.chunk_start_offset),
        )
        heap: list = []
        seq = 0
        i = 0
        with open(self.mcap_path, "rb") as f:
            while i < len(chunks) or heap:
                while i < len(chunks) and (not heap or chunks[i].message_start_time <= heap[0][0]):
                    for cid, log_time, data in self._chunk_messages(f, chunks[i], wanted):
                        heapq.heappush(heap, (log_time, seq, cid, data))
                        seq += 1
                    i += 1
                if heap:
                    log_time, _, cid, data = heapq.heappop(heap)
                    yield wanted[cid], cid, log_time, data

    def _chunk_messages(self, f, index, wanted):
        """The wanted messages of one chunk: (channel id, log time, data); CRC checked."""
        where = f"{self.mcap_path}: chunk at byte {index.chunk_start_offset}"
        hint = f"run `comfort_eval repair {self.path}`"
        f.seek(index.chunk_start_offset)
        rec = f.read(index.chunk_length)
        try:
            if rec[0] != 0x06:
                raise ValueError("not a chunk record")
            _, _, size, crc, name_len = _CHUNK_HEAD.unpack_from(rec, 9)
            pos = 9 + _CHUNK_HEAD.size
            compression = rec[pos : pos + name_len].decode()
            pos += name_len
            (n,) = _U64.unpack_from(rec, pos)
            body = rec[pos + 8 : pos + 8 + n]
            if len(body) != n:
                raise ValueError("truncated")
            data = _decompress(compression, body, size)
            if crc and zlib.crc32(data) != crc:
                raise ValueError("CRC mismatch")
        except Exception as exc:
            raise BagError(f"{where}: corrupt data ({exc}); {hint}") from None
        out = []
        pos, end = 0, len(data)
        unpack_len, unpack_msg = _U64.unpack_from, _MSG_HEAD.unpack_from
        while pos < end:
            op = data[pos]
            (n,) = unpack_len(data, pos + 1)
            if op == 0x05:
                cid, _, log_time, _ = unpack_msg(data, pos + 9)
                if cid in wanted:
                    out.append((cid, log_time, data[pos + 9 + _MSG_HEAD.size : pos + 9 + n]))
            pos += 9 + n
        if pos != end:
            raise BagError(f"{where}: corrupt data (records overrun the chunk); {hint}")
        return out


_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression len
_MSG_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_U64 = struct.Struct("<Q")


def _decompress(compression: str, body: bytes, size: int) -> bytes:
    if compression == "":
        return bytes(body)
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(body, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(body)
    raise ValueError(f"unsupported chunk compression {compression!r}")


def _types_from_schema(schema) -> dict:
    """rosbags type definitions from a `ros2msg` schema (with its MSG: dependencies)."""
    text = schema.data.decode()
    types = {}
    sep = "=" * 80 + "\n"
    parts = text.split(sep)
    types.update(get_types_from_msg(parts[0], schema.name))
    for part in parts[1:]:
        head, _, body = part.partition("\n")
        name = head.removeprefix("MSG: ").strip()
        if "/msg/" not in name and name.count("/") == 1:
            name = name.replace("/", "/msg/")
        types.update(get_types_from_msg(body, name))
    return types


def _read_summary(mcap_path: Path, repair_hint: str):
    size = mcap_path.stat().st_size
    with open(mcap_path, "rb") as f:
        head = f.read(len(_MCAP_MAGIC))
        if head != _MCAP_MAGIC:
            raise BagError(f"{mcap_path}: not an MCAP file")
        f.seek(max(0, size - len(_MCAP_MAGIC)))
        if size < 2 * len(_MCAP_MAGIC) + 29 or f.read() != _MCAP_MAGIC:
            raise BagError(f"{mcap_path}: {_TRUNCATED}, {repair_hint}")
        f.seek(0)
        try:
            summary = make_reader(f).get_summary()
        except Exception as exc:
            raise BagError(f"{mcap_path}: corrupt MCAP summary ({exc}); {repair_hint}") from None
    if summary is None:
        raise BagError(f"{mcap_path}: no MCAP summary; {repair_hint}")
    return summary


# ======================================================================================
@dataclass
class RepairReport:
    """What `repair` recovered and lost."""

    path: Path
    chunks_recovered: int = 0
    counts: dict = field(default_factory=dict)  # topic -> messages recovered
    start_ns: int | None = None
    end_ns: int | None = None  # last recovered log time
    lost_bytes: int = 0  # bytes of the damaged tail dropped
    lost_span_ns: tuple | None = None  # (start, end) log times of a partial chunk, if known
    problem: str = ""  # what was wrong ('' if the MCAP was intact)
    rebuilt: bool = False  # the MCAP file was rewritten
    topic_end_ns: dict = field(default_factory=dict)  # topic -> last recovered log time
    acknowledged_ns: int | None = None  # the recorder's last acknowledged progress
    plant_steps: int | None = None  # the plant's step count, from its last diagnostics

    @property
    def state_end_ns(self) -> int | None:
        return self.topic_end_ns.get(STATE_TOPIC)

    @property
    def lost_steps(self) -> int:
        """Steps the recorder acknowledged (or the plant reported) that were not recovered."""
        end = self.state_end_ns
        have = -1 if end is None else end // STEP_NS
        want = max(-1 if self.acknowledged_ns is None else self.acknowledged_ns // STEP_NS,
                   -1 if self.plant_steps is None else self.plant_steps)
        return max(0, want - have)

    @property
    def messages_recovered(self) -> int:
        return sum(self.counts.values())

    def __str__(self) -> str:
        lines = [f"{self.path}: {self.problem or 'MCAP intact'}"]
        span = ""
        if self.start_ns is not None:
            span = f", log time {self.start_ns * 1e-9:.3f} .. {self.end_ns * 1e-9:.3f} s"
        lines.append(
            f"  recovered {self.messages_recovered} messages in "
            f"{self.chunks_recovered} chunks{span}"
        )
        for topic, n in sorted(self.counts.items()):
            lines.append(f"    {topic}: {n}")
        if self.lost_bytes:
            lost = f"  lost {self.lost_bytes} bytes of damaged tail"
            if self.lost_span_ns:
                a, b = self.lost_span_ns
                lost += f" (a partial chunk of log time {a * 1e-9:.3f} .. {b * 1e-9:.3f} s)"
            lines.append(lost)
        end = self.state_end_ns
        have = "no state" if end is None else f"states to t = {end * 1e-9:.4f} s"
        if self.acknowledged_ns is not None:
            lines.append(f"  the recorder acknowledged t = {self.acknowledged_ns * 1e-9:.4f} s;"
                         f" recovered {have}")
        if self.plant_steps is not None:
            lines.append(f"  the plant reported {self.plant_steps} steps in its diagnostics")
        if self.lost_steps:
            lines.append(f"  lost {self.lost_steps} steps ({self.lost_steps * STEP_NS * 1e-9:.4f}"
                         " s) of acknowledged data")
        elif not self.lost_bytes:
            lines.append("  nothing lost" if self.acknowledged_ns is not None else
                         "  nothing lost on disk (no recorder progress file to compare with)")
        return "\n".join(lines)


def repair(path) -> RepairReport:
    """Rebuild the bag in directory `path` after its writer died (SIGKILL, power loss).

    Keeps every intact chunk of the MCAP (CRC checked) and the schemas and channels (with
    their QoS and type hashes), rewrites the MCAP with a summary if it had none or was
    damaged, and (re)writes metadata.yaml from what was recovered. Raises BagError when there
    is nothing to recover.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f"{path}: no such bag directory")
    mcaps = sorted(path.glob("*.mcap"))
    if len(mcaps) != 1:
        raise BagError(f"{path}: expected one .mcap file, found {len(mcaps)}")
    mcap_path = mcaps[0]
    report = RepairReport(path)
    try:
        _read_summary(mcap_path, "")
        intact = True
    except BagError as exc:
        intact = False
        report.problem = str(exc).removeprefix(f"{mcap_path}: ").rstrip(" ,;")
    scan = _scan(mcap_path, report)
    if not scan.channels:
        raise BagError(f"{mcap_path}: no intact channel record; nothing to recover")
    if not intact:
        _rewrite(mcap_path, scan)
        report.rebuilt = True
    topics = []
    for cid, ch in scan.channels.items():
        qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "[]")) or []
        schema = scan.schemas.get(ch.schema_id)
        topics.append(
            (
                ch.topic,
                schema.name if schema else "",
                qos,
                ch.metadata.get("topic_type_hash", ""),
                scan.counts.get(cid, 0),
            )
        )
    report.counts = {t[0]: t[4] for t in topics}
    report.topic_end_ns = {scan.channels[c].topic: t for c, t in scan.ends.items()
                           if c in scan.channels}
    report.acknowledged_ns = read_progress(path)
    if not (path / METADATA_FILE).exists() or not intact:
        if not (path / METADATA_FILE).exists() and intact:
            report.problem = f"{METADATA_FILE} missing"
        _write_metadata(
            path,
            _metadata(mcap_path.name, topics, report.start_ns, report.end_ns, scan.custom_data),
        )
    report.plant_steps = _plant_steps(path, report.topic_end_ns)
    return report


def _plant_steps(path: Path, ends: dict) -> int | None:
    """The plant's step count in its last recovered /diagnostics (key `steps`), or None."""
    if DIAGNOSTICS_TOPIC not in ends:
        return None
    steps = None
    try:
        for _, _, msg in BagReader(path).messages([DIAGNOSTICS_TOPIC]):
            for st in msg.status:
                if st.name == "plant_node":
                    for kv in st.values:
                        if kv.key == "steps" and kv.value.isdigit():
                            steps = max(steps or 0, int(kv.value))
    except BagError:
        return None
    return steps


@dataclass
class _Scan:
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    counts: dict = field(default_factory=dict)
    header: Header | None = None
    custom_data: dict = field(default_factory=dict)
    good_end: int = 0  # file offset after the last intact record
    ends: dict = field(default_factory=dict)  # channel id -> last log time


def _scan(mcap_path: Path, report: RepairReport) -> _Scan:
    """Read records in file order until the first damaged one; count what is intact."""
    scan = _Scan()
    size = mcap_path.stat().st_size
    with open(mcap_path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=True, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Header):
                    scan.header = record
                elif isinstance(record, Schema):
                    scan.schemas[record.id] = record
                elif isinstance(record, Channel):
                    scan.channels[record.id] = record
                elif isinstance(record, Chunk):
                    _scan_chunk(record, scan, report)
                elif isinstance(record, Footer):
                    scan.good_end = size  # the closing magic follows
                    break
                scan.good_end = f.tell()
        except Exception:  # the damaged tail: stop at the last intact record
            pass
        report.lost_bytes = max(0, size - scan.good_end)
        if report.lost_bytes:
            report.lost_span_ns = _partial_chunk_span(f, scan.good_end, size)
    return scan


def _scan_chunk(chunk: Chunk, scan: _Scan, report: RepairReport):
    """Account for the records of one intact chunk (the reader checked its CRC)."""

    records = breakup_chunk(chunk, validate_crc=True)
    for r in records:
        if isinstance(r, Schema):
            scan.schemas[r.id] = r
        elif isinstance(r, Channel):
            scan.channels[r.id] = r
        elif isinstance(r, Message):
            scan.counts[r.channel_id] = scan.counts.get(r.channel_id, 0) + 1
            if r.log_time > scan.ends.get(r.channel_id, -1):
                scan.ends[r.channel_id] = r.log_time
            if report.start_ns is None or r.log_time < report.start_ns:
                report.start_ns = r.log_time
            if report.end_ns is None or r.log_time > report.end_ns:
                report.end_ns = r.log_time
    report.chunks_recovered += 1


def _partial_chunk_span(f, offset: int, size: int):
    """(start, end) log times of a truncated chunk record at `offset`, if one starts there."""
    f.seek(offset)
    head = f.read(9 + 16)
    if len(head) == 25 and head[0] == 0x06:
        start, end = struct.unpack_from("<QQ", head, 9)
        return start, end
    return None


def _rewrite(mcap_path: Path, scan: _Scan):
    """Copy the intact prefix's data into a fresh MCAP with a summary, replace the file."""

    tmp = mcap_path.with_suffix(".mcap.repair")
    with open(mcap_path, "rb") as src, open(tmp, "wb") as dst:
        writer = Writer(dst, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
        header = scan.header
        writer.start(
            profile=header.profile if header else MCAP_PROFILE,
            library=(header.library if header else LIBRARY) + " (repaired)",
        )
        schema_ids, channel_ids = {}, {}

        def channel_of(cid):
            if cid not in channel_ids:
                ch = scan.channels[cid]
                sid = ch.schema_id
                if sid not in schema_ids:
                    s = scan.schemas[sid]
                    schema_ids[sid] = writer.register_schema(s.name, s.encoding, s.data)
                channel_ids[cid] = writer.register_channel(
                    ch.topic, ch.message_encoding, schema_ids[sid], dict(ch.metadata)
                )
            return channel_ids[cid]

        for cid in sorted(scan.channels):
            channel_of(cid)
        src.seek(0)
        end = scan.good_end
        reader = StreamReader(
            _Bounded(src, end), skip_magic=False, emit_chunks=True, validate_crcs=True
        )
        for record in reader.records:
            if isinstance(record, Footer):
                break
            if isinstance(record, Chunk):
                for r in breakup_chunk(record, validate_crc=True):
                    if isinstance(r, Message) and r.channel_id in scan.channels:
                        writer.add_message(
                            channel_of(r.channel_id), r.log_time, r.data, r.publish_time, r.sequence
                        )
                writer.flush()  # keep the original chunk boundaries (<= 1 s each)
            elif isinstance(record, Message) and record.channel_id in scan.channels:
                writer.add_message(
                    channel_of(record.channel_id),
                    record.log_time,
                    record.data,
                    record.publish_time,
                    record.sequence,
                )
            if src.tell() >= end:
                break
        writer.finish()
        dst.flush()
        os.fsync(dst.fileno())
    os.replace(tmp, mcap_path)


class _Bounded:
    """A read-only view of a file up to `end` (the intact prefix)."""

    def __init__(self, f, end: int):
        self._f = f
        self._end = end

    def read(self, n: int = -1) -> bytes:
        left = self._end - self._f.tell()
        if left <= 0:
            return b""
        return self._f.read(left if n is None or n < 0 else min(n, left))

    def tell(self) -> int:
        return self._f.tell()

    def seek(self, *args):
        return self._f.seek(*args)


__all__ = [
    "BagError",
    "BagReader",
    "BagWriter",
    "RepairReport",
    "qos_dict",
    "repair",
    "ros_type_name",
    "serialize",
    "to_rosbags",
    "typestore",
]
