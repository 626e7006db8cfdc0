"""Writing a rosbag2 bag with MCAP storage (metadata version 9, as Jazzy's rosbag2 writes it).

The MCAP data is written in chunks of at most `chunk_span_ns` of log time (1 s) or
`chunk_bytes` (1 MiB), zstd-compressed with a CRC, each chunk flushed to the OS as soon as it
is complete, so that a killed writer leaves a file readable up to its last complete chunk.
`close()` writes the MCAP summary (schemas, channels, chunk indexes, statistics), the
`rosbag2` metadata record and then `metadata.yaml`. `write_message` serialises with rosbags:
rclpy's `serialize_message` can append trailing bytes that strict readers reject.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from mcap.writer import CompressionType, Writer

from .errors import BagError
from .messages import ros_type_name, serialize, typestore
from .metadata import bag_metadata, dump_yaml, qos_dict, write_metadata

MCAP_PROFILE = "ros2"
LIBRARY = "cabrig comfort_eval.bag"
CHUNK_SPAN_NS = 1_000_000_000  # ns of log time per MCAP chunk at most
CHUNK_BYTES = 1 << 20  # uncompressed bytes per MCAP chunk at most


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
                "offered_qos_profiles": dump_yaml(qos_profiles),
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
        return bag_metadata(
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
            "rosbag2", {"serialized_metadata": dump_yaml(info["rosbag2_bagfile_information"])}
        )
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self.closed = True
        write_metadata(self.path, info)

    def _check_open(self):
        if self.closed:
            raise BagError(f"{self.path}: bag already closed")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
