"""Recording core (no rclpy): log times, progress, statistics; `recorder_node` adapts it to ROS.

Log time of a stored message (`log_time` parameter of the node):
- `stamp` (default): messages whose type starts with a `std_msgs/Header` or a
  `builtin_interfaces/Time` (JointState, Imu, DiagnosticArray, rosgraph_msgs/Clock) are logged
  at that stamp, read from the CDR bytes (offset 4, after the encapsulation header). In
  lockstep this is the exact step time k * DT_NS, whatever order the subscriptions deliver
  in; the receive time in sim time is only as exact as the recorder's /clock subscription,
  which races the data topics. A stamp of 0 once the bag holds log times past 1 s is an
  unset header: the receive time is used (a stamp of 0 at the start is step 0). Messages
  without a stamp (std_msgs/String) get the receive time of the node's clock (sim time with
  use_sim_time:=true, which lockstep runs need: else /diagnostics land at wall times).
- `receive`: every message at its receive time, as rosbag2 does.

Progress (the back-pressure signal of architecture.md step 6) is the newest header stamp of
the progress topic (`/cab/suspension/state`) handed to the bag writer, but never ahead of the
newest stamp stored of the other per-step topics the plant publishes with the state (`gate`:
/clock, the IMUs, applied force, end stops; each once it has delivered a message). Across
subscriptions nothing orders delivery: when DDS drops a packet of one topic under load and
repairs it only at the next heartbeat, that topic lags while the state moves on, and a plant
held back by the state alone could overwrite the lagging writer's history (KEEP_LAST 200).
Gating on the slowest of them keeps every sample in its writer's history until it is stored.
"Stored" means handed to the bag writer; a killed recorder loses at most the open chunk
(<= 1 s of log time).

Time plausibility (cabrig_common.plausibility, issue 14): a header stamp is trusted (as log time
and for progress) only up to `FUTURE_S` ahead of max(the receive clock, the newest stamp
trusted so far); a stamp further ahead is logged at the receive time, counted in
`implausible[topic]` and never moves progress. Streams that creep forward step by step (the
road rig's look-ahead) pass; one message cannot jump the log time or the progress.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from cabrig_common.cdr import leading_stamp_ns
from cabrig_common.names import DT_NS
from cabrig_common.plausibility import MAX_LOOKAHEAD_STEPS

from .bag import BagWriter, typestore

FUTURE_S = MAX_LOOKAHEAD_STEPS * DT_NS * 1e-9  # s a stamp may be ahead (the road look-ahead)
_FUTURE_NS = MAX_LOOKAHEAD_STEPS * DT_NS

LOG_TIME_MODES = ("stamp", "receive")
_UNSET_STAMP_AFTER_NS = 1_000_000_000


def has_leading_stamp(msgtype: str) -> bool:
    """True if the first field of `msgtype` is (or starts with) a builtin_interfaces/Time."""
    store = typestore()
    seen = 0
    while msgtype != "builtin_interfaces/msg/Time":
        if msgtype not in store.fielddefs or seen > 8:
            return False
        _, fields = store.fielddefs[msgtype]
        if not fields:
            return False
        _, (kind, detail) = fields[0]
        if int(kind) != 2:  # not a nested message
            return False
        msgtype, seen = detail, seen + 1
    return True


@dataclass
class TopicStats:
    messages: int = 0
    bytes: int = 0


class Recording:
    """Stores CDR messages in a BagWriter with the log-time policy above; tracks progress.

    `progress_topic`: the topic whose newest stored stamp is the progress (ns), held back to
    the newest stamp stored of the slowest `gate` topic. `now_ns()`: the receive clock (the
    node's clock, sim time with use_sim_time), asked only when needed.
    """

    def __init__(
        self,
        writer: BagWriter,
        now_ns,
        log_time: str = "stamp",
        progress_topic: str = "",
        gate=(),
    ):
        if log_time not in LOG_TIME_MODES:
            raise ValueError(f"log_time {log_time!r}; valid: {', '.join(LOG_TIME_MODES)}")
        self.writer = writer
        self.now_ns = now_ns
        self.log_time = log_time
        self.progress_topic = progress_topic
        self.progress_ns: int | None = None
        self._newest: dict[str, int] = {}  # newest stamp stored of the progress/gate topics
        self._gate = set(gate) | {progress_topic}
        self.stats: dict[str, TopicStats] = {}
        self._stamped: dict[str, bool] = {}
        self.started_wall = time.monotonic()
        self.implausible: dict[str, int] = {}  # topic -> stamps refused (too far ahead)
        self._trusted_ns = -1  # newest stamp trusted so far

    def plausible(self, stamp: int) -> bool:
        """A stamp at most FUTURE_S ahead of max(receive clock, newest trusted stamp)."""
        if stamp <= self._trusted_ns + _FUTURE_NS:
            ok = True
        else:
            ok = stamp <= self.now_ns() + _FUTURE_NS
        if ok and stamp > self._trusted_ns:
            self._trusted_ns = stamp
        return ok

    def add_topic(self, name: str, msgtype: str, qos_profiles=None, type_hash=None) -> None:
        self.writer.add_topic(name, msgtype, qos_profiles=qos_profiles, type_hash=type_hash)
        self._stamped[name] = self.log_time == "stamp" and has_leading_stamp(msgtype)
        self.stats.setdefault(name, TopicStats())

    def has_topic(self, name: str) -> bool:
        return name in self._stamped

    def store(self, topic: str, cdr) -> int:
        """Store one message just received; returns its log time (ns)."""
        stamp = None
        if self._stamped[topic] and len(cdr) >= 12:
            t = stamp = leading_stamp_ns(cdr)
            if t <= 0 and (self.writer.end_ns or 0) >= _UNSET_STAMP_AFTER_NS:
                t = self.now_ns()  # an unset header late in the run
            elif not self.plausible(t):
                self.implausible[topic] = self.implausible.get(topic, 0) + 1
                t = self.now_ns()
                stamp = -1  # moves no progress
        else:
            t = self.now_ns()
        t = max(t, 0)
        self.writer.write(topic, t, cdr)
        s = self.stats[topic]
        s.messages += 1
        s.bytes += len(cdr)
        if topic in self._gate:
            if stamp is None:  # log_time:=receive: progress is still made of stamps
                stamp = leading_stamp_ns(cdr) if len(cdr) >= 12 else t
                if not self.plausible(stamp):
                    self.implausible[topic] = self.implausible.get(topic, 0) + 1
                    stamp = -1
            if stamp > self._newest.get(topic, -1):
                self._newest[topic] = stamp
                self._update_progress()
        return t

    def expect(self, topic: str) -> None:
        """Hold progress back until gate topic `topic` (known to be published) delivers."""
        if topic in self._gate:
            self._newest.setdefault(topic, -1)

    def _update_progress(self) -> None:
        newest = self._newest
        if self.progress_topic in newest:
            p = min(newest.values())
            if p >= 0 and (self.progress_ns is None or p > self.progress_ns):
                self.progress_ns = p

    @property
    def messages(self) -> int:
        return sum(s.messages for s in self.stats.values())

    @property
    def bytes(self) -> int:
        return sum(s.bytes for s in self.stats.values())

    def close(self) -> None:
        self.writer.close()

    def summary(self) -> str:
        wall = max(time.monotonic() - self.started_wall, 1e-9)
        lines = [
            f"bag {self.writer.path}: {self.messages} messages, {self.bytes} bytes, "
            f"{self.messages / wall:.0f} msg/s over {wall:.1f} s wall"
        ]
        for name, s in sorted(self.stats.items()):
            lines.append(f"  {name}: {s.messages}")
        return "\n".join(lines)
