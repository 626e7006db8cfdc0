"""Reading a rosbag2 bag with MCAP storage.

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
the bag's own schemas). They are streamed chunk by chunk (`chunks.log_time_order`): memory
stays bounded for long bags. `messages(raw=True)` yields the CDR bytes instead. Every problem
raises `BagError` naming the file and the problem; a bag whose writer was killed says
"truncated, run `comfort_eval repair DIR`".
"""

from __future__ import annotations

from pathlib import Path

import yaml

from .chunks import log_time_order, read_summary
from .errors import BagError, repair_hint
from .messages import types_from_schema, typestore
from .metadata import read_metadata


class BagReader:
    """Reads a rosbag2 bag with MCAP storage (see the module docstring)."""

    def __init__(self, path):
        self.path = Path(path)
        info, self.mcap_path = read_metadata(self.path)
        self.metadata = info
        self._summary = read_summary(self.mcap_path, repair_hint(self.path))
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
                store.register(types_from_schema(schema))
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
        wanted = {cid: ch.topic for cid, ch in self._channels.items()
                  if topics is None or ch.topic in topics}
        for cid, log_time, data in log_time_order(self.mcap_path, self._summary.chunk_indexes,
                                                  wanted, repair_hint(self.path)):
            topic = wanted[cid]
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
