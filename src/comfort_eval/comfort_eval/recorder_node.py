"""bag_recorder_node: records the cabrig topics into a rosbag2 bag (MCAP), losing nothing.

Subscribes (raw CDR, reliable, deep history) to every topic of the design
(`cabrig_common.names.RECORDED_TOPICS`) and every `/cab/controllers/*/command` it discovers, or
to the topics given in `topics`; stores the bytes as received with the publishers' offered QoS
and RIHS01 type hashes (from the graph); publishes its progress on `/bag_recorder/progress`
(rosgraph_msgs/Clock = the stamp of the newest `/cab/suspension/state` stored), which holds a
plant started with `wait_for_recorder:=true` back (architecture.md step 6). SIGINT/SIGTERM
close the bag (summary, metadata.yaml). See `comfort_eval.recorder` for the log-time policy.
"""

from __future__ import annotations

import importlib
import re
import signal
import time
from datetime import UTC, datetime

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

from cabrig_common import names, qos
from cabrig_common.diagnostics import WARN, Diagnostics
from cabrig_common.node_runner import CabrigNode, main_for
from cabrig_common.params import ConfigError, Param, ParamSet, duration, integer, one_of

from .bag import BagError, BagWriter, ProgressFile, qos_dict, typestore
from .recorder import FUTURE_S, LOG_TIME_MODES, Recording

HELP = """\
bag_recorder_node: record the cabrig topics into a rosbag2 bag (MCAP storage).

usage: bag_recorder_node [--ros-args -p bag:=DIR -p topics:=[/a,/b] ...]

parameters:
  bag            bag directory to create (must not exist or be empty);
                 default bags/rosbag2_<UTC date-time>
  topics         topics to record; unset = every topic of the design plus every
                 /cab/controllers/*/command discovered
  depth          subscription history depth (messages), default 1000
  log_time       stamp (default: header stamp of stamped messages) | receive
  progress_every publish /bag_recorder/progress every N stored states (default 4)
  wait_for_topics  create the progress publisher (which lets a plant with
                 wait_for_recorder:=true start) only once these topics have publishers,
                 all matched; unset = state, road posts, steering, damper command
                 (those recorded)
  use_sim_time   true in lockstep (log times and receive clock follow /clock)

SIGINT/SIGTERM store what is still queued (until 0.2 s without a message, at most 3 s; a
second signal stops at once), then close the bag (MCAP summary, metadata.yaml). After a
SIGKILL run `comfort_eval repair DIR`.
"""

CONTROLLER_COMMAND = re.compile(r"^/cab/controllers/[^/]+/command$")
# Published by the plant once per step, stamped t_k, with the state (architecture.md step 2).
PLANT_STEP_TOPICS = (names.CLOCK, *names.IMU_TOPICS, names.DAMPER_APPLIED, names.END_STOPS)
# Publishers that exist before a lockstep plant starts (the plant needs them): the progress
# publisher (which lets the plant start) waits for them, so that DDS discovery has matched
# them with the recorder before their first message.
START_TOPICS = (names.STATE, names.ROAD_POSTS, names.STEERING, names.DAMPER_COMMAND)
# published transient local (qos.LATCHED, qos.STREAM_HISTORY): subscribed so from the start
LATCHED_TOPICS = {names.CONTROLLER_ACTIVE, names.ROAD_POSTS, names.STEERING}
GRAPH_PERIOD = 0.25  # s wall: topic discovery, QoS adaptation, progress publisher readiness
START_PERIOD = 0.05  # s wall: the same until the progress publisher exists (start-up)
FLUSH_AFTER = 1.0  # s wall: an open chunk older than this is flushed (SIGKILL safety)
DRAIN_IDLE = 0.2  # s wall without a message after a stop signal: the queues are empty
DRAIN_MAX = 3.0  # s wall: close after a stop signal at the latest (data may still stream)
READY_GRACE = 0.5  # s wall between matching the loop publishers and announcing progress


def _duration_dict(d) -> dict:
    ns = d.nanoseconds
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def offered_qos(profile) -> dict:
    """An rclpy QoSProfile (as discovered) in rosbag2's metadata-v9 form."""
    return qos_dict(
        history=profile.history.name.lower(),
        depth=profile.depth,
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        liveliness=profile.liveliness.name.lower(),
        deadline=_duration_dict(profile.deadline),
        lifespan=_duration_dict(profile.lifespan),
        liveliness_lease_duration=_duration_dict(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def message_class(msgtype: str):
    """The rclpy message class of `pkg/msg/Type`."""
    pkg, kind, name = msgtype.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ImportError, AttributeError):
        raise ConfigError(f"message type {msgtype} is not installed") from None


class BagRecorderNode(CabrigNode):
    """`host`: the node whose process this recorder is composed into (its companion, e.g.
    cabrig_study's plant_with_recorder): a stop signal ends the host, whose runner then lets
    this node store what is still in flight (`draining`) before it closes the bag."""

    def __init__(self, host: CabrigNode | None = None):
        super().__init__("bag_recorder")
        self._host = host
        self.params = ParamSet(
            self,
            [
                Param(
                    "bag",
                    "",
                    "bag directory to create ('' = bags/rosbag2_<UTC time>)",
                    read_only=True,
                ),
                Param(
                    "depth", 1000, "subscription history depth (messages)", integer(1, 100_000),
                    read_only=True,
                ),
                Param(
                    "log_time",
                    "stamp",
                    "log time: header stamp or receive time",
                    one_of(LOG_TIME_MODES),
                    read_only=True,
                ),
                Param(
                    "progress_every", 4, "publish progress every N stored states",
                    integer(1, 10_000),
                ),
                Param(
                    "flush_after",
                    FLUSH_AFTER,
                    "flush an open chunk older than this (s wall)",
                    duration(60.0),
                ),
            ],
        )
        topics = self.declare_parameter(
            "topics",
            Parameter.Type.STRING_ARRAY,  # unset = the design's set + controller commands
            ParameterDescriptor(
                description="topics to record (unset = the design's set + controller commands)",
                read_only=True,
            ),
        ).value
        wait_for = self.declare_parameter(
            "wait_for_topics",
            Parameter.Type.STRING_ARRAY,
            ParameterDescriptor(
                description="announce progress only once these topics have publishers "
                "(unset = those of the lockstep start among the recorded topics)",
                read_only=True,
            ),
        ).value
        p = self.params.values
        self.explicit = [t for t in (topics or []) if t]
        bad = [t for t in self.explicit if not t.startswith("/")]
        if bad:
            raise ConfigError(f"topics must be absolute names, got {', '.join(bad)}")
        bag = p["bag"] or f"bags/rosbag2_{datetime.now(UTC):%Y_%m_%d-%H_%M_%S}"
        try:
            writer = BagWriter(bag, custom_data={"recorder": "cabrig bag_recorder_node"})
        except (BagError, OSError) as exc:
            raise ConfigError(f"bag {bag!r}: {exc}") from None
        # every acknowledged progress also goes beside the bag: `comfort_eval repair` compares
        self._progress_file = ProgressFile(writer.path)
        clock = self.get_clock()
        self.recording = Recording(
            writer, lambda: clock.now().nanoseconds, p["log_time"], names.STATE, PLANT_STEP_TOPICS
        )
        self.depth = p["depth"]
        self.subs: dict[str, object] = {}  # topic -> subscription
        self._generation: dict[str, int] = {}  # topic -> count of its subscriptions so far
        self.sub_qos: dict[str, QoSProfile] = {}
        self.types: dict[str, str] = {}
        self.diag = Diagnostics(self)
        self.progress_pub = None
        self._ready_since = None
        self._published_ns = None
        self._chunk_wall = None
        self._closed = False
        self._warned: set[str] = set()
        self._last_message = time.monotonic()
        self._stop_requested = None  # monotonic time of the stop (signal or the host's end)
        self._stop_now = False  # a second signal: close without draining
        # SIGINT/SIGTERM drain what is still queued before the bag is closed (rclpy's own
        # handler would shut the context down at once and drop the backlog).
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        wanted = self.explicit or list(names.RECORDED_TOPICS)
        if wait_for is None:
            wait_for = [t for t in START_TOPICS if t in wanted]
        self.wait_for = [t for t in wait_for if t]
        for topic in wanted:
            if topic in names.RECORDED_TOPICS:
                self._subscribe(topic, names.RECORDED_TOPICS[topic])
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._graph_timer = self.create_timer(START_PERIOD, self._on_graph, clock=steady)
        self.get_logger().info(f"recording into {writer.path} ({len(self.subs)} topics so far)")
        self._on_graph()

    # -- subscriptions ------------------------------------------------------------------
    def _qos_for(self, topic: str, publishers) -> QoSProfile:
        """Reliable, deep, volatile; transient local / best effort only to match publishers."""
        if publishers:
            latched = all(
                i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in publishers
            )
            reliable = all(
                i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in publishers
            )
        else:
            latched, reliable = topic in LATCHED_TOPICS, True
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )

    def _subscribe(self, topic: str, msgtype: str, publishers=()) -> None:
        profile = self._qos_for(topic, publishers)
        old = self.subs.pop(topic, None)
        if old is not None:
            self.destroy_subscription(old)
            self.get_logger().info(f"{topic}: resubscribed to match the publishers' QoS")
        self.types[topic] = msgtype
        self.sub_qos[topic] = profile
        store = self.recording.store
        ensure = self._ensure_topic
        # progress can move with any of them: whichever of a step's messages is stored last
        gate = topic == names.STATE or topic in PLANT_STEP_TOPICS
        self._generation[topic] = generation = self._generation.get(topic, 0) + 1

        def on_message(data, topic=topic):
            if self._generation[topic] != generation:
                return  # a replaced subscription's last delivery: the new one gets it again
            self._last_message = time.monotonic()
            if not self.recording.has_topic(topic):
                ensure(topic)
            store(topic, data)
            if gate:
                self._maybe_publish_progress()

        self.subs[topic] = self.create_subscription(
            message_class(msgtype), topic, on_message, profile, raw=True
        )

    def _ensure_topic(self, topic: str) -> None:
        """Add `topic` to the bag with its publishers' offered QoS and type hash."""
        infos = self.get_publishers_info_by_topic(topic)
        msgtype = self.types[topic]
        hashes = {str(i.topic_type_hash) for i in infos if i.topic_type == msgtype}
        type_hash = hashes.pop() if len(hashes) == 1 else None
        self.recording.add_topic(
            topic,
            msgtype,
            qos_profiles=[offered_qos(i.qos_profile) for i in infos],
            type_hash=type_hash,
        )

    def _wanted(self, topic: str) -> bool:
        if self.explicit:
            return topic in self.explicit
        return topic in names.RECORDED_TOPICS or bool(CONTROLLER_COMMAND.match(topic))

    def _on_graph(self) -> None:
        """Discover topics, adapt QoS to the publishers, announce progress when ready."""
        try:
            self._graph_step()
        except Exception:
            if self.context.ok():
                raise
            # SIGINT/SIGTERM shut the context down while this timer ran: the runner closes

    def _on_signal(self, signum, frame) -> None:
        if self._stop_requested is not None:  # a second signal: stop now
            self._stop_now = True
            self.finish(0)
            return
        self._stop_requested = time.monotonic()
        self.get_logger().info("stopping: storing what is still queued, then closing the bag")
        if self._host is not None:
            self._host.finish(0)  # its runner drains this node, then closes it

    def draining(self) -> bool:
        """After a stop (asked from then on): True while messages still arrive, until
        DRAIN_IDLE without one or DRAIN_MAX after the stop; False after a second signal."""
        now = time.monotonic()
        if self._stop_requested is None:
            self._stop_requested = now
        return not self._stop_now and (now - self._last_message < DRAIN_IDLE
                                       and now - self._stop_requested < DRAIN_MAX)

    def _maybe_stop(self) -> None:
        """Standalone, after a stop signal: finish once the queues are drained."""
        if self._host is None and self._stop_requested is not None and not self.draining():
            self.finish(0)

    def _graph_step(self) -> None:
        self._maybe_stop()
        for topic, types in self.get_topic_names_and_types():
            if not self._wanted(topic) or not types:
                continue
            msgtype = types[0]
            infos = self.get_publishers_info_by_topic(topic)
            if topic not in self.subs:
                if not infos or topic in self._warned:
                    continue
                if msgtype not in typestore().types:  # no schema to write for it
                    self._warned.add(topic)
                    self.diag.problem(
                        WARN,
                        f"{topic}: type {msgtype} unknown to rosbags' Jazzy typestore; "
                        "not recorded",
                    )
                    continue
                self._subscribe(topic, msgtype, infos)
                continue
            if infos and self.types[topic] != msgtype and topic not in self._warned:
                self._warned.add(topic)
                self.diag.problem(
                    WARN, f"{topic}: published as {msgtype}, recording {self.types[topic]}"
                )
            if (
                infos
                and self._qos_for(topic, infos) != self.sub_qos[topic]
                and (not self.recording.has_topic(topic))
            ):
                self._subscribe(topic, msgtype, infos)
            if infos and not self.recording.has_topic(topic):
                self._ensure_topic(topic)
        self._maybe_announce()
        self._maybe_flush()
        self._report()

    def _maybe_announce(self) -> None:
        """Create the progress publisher once the start-up publishers are there and every
        known publisher is matched, plus a grace period for the publishers' side to match."""
        if self.progress_pub is not None:
            return
        ready = all(self.count_publishers(t) > 0 for t in self.wait_for)
        for topic, sub in self.subs.items():
            if sub.get_publisher_count() < self.count_publishers(topic):
                ready = False
        now = time.monotonic()
        if not ready:
            self._ready_since = None
            return
        self._ready_since = self._ready_since or now
        if now - self._ready_since >= READY_GRACE:
            for topic in self.subs:
                if self.count_publishers(topic):
                    self.recording.expect(topic)
            self.progress_pub = self.create_publisher(ClockMsg, names.RECORDER_PROGRESS, qos.EVENTS)
            self._graph_timer.timer_period_ns = round(GRAPH_PERIOD * 1e9)  # its steady pace
            self.get_logger().info(f"subscribed and matched; progress on {names.RECORDER_PROGRESS}")

    # -- progress and flushing ----------------------------------------------------------
    def _maybe_publish_progress(self) -> None:
        progress = self.recording.progress_ns
        every = self.params.values["progress_every"] * names.DT_NS
        if self._published_ns is None or progress - self._published_ns >= every:
            self._publish_progress()

    def _publish_progress(self) -> None:
        progress = self.recording.progress_ns
        if self.progress_pub is None or progress is None or progress == self._published_ns:
            return
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(progress, 1_000_000_000)
        self._progress_file.write(progress)  # before the plant may rely on it
        self.progress_pub.publish(msg)
        self._published_ns = progress

    def _maybe_flush(self) -> None:
        writer = self.recording.writer
        now = time.monotonic()
        if not writer.pending_bytes:
            self._chunk_wall = None
            return
        self._chunk_wall = self._chunk_wall or now
        if now - self._chunk_wall >= self.params.values["flush_after"]:
            writer.flush()
            self._chunk_wall = None

    def _report(self) -> None:
        self._publish_progress()
        rec = self.recording
        d = self.diag
        for topic, s in rec.stats.items():
            d.set(f"messages {topic}", s.messages)
        d.set("messages", rec.messages)
        for topic, n in rec.implausible.items():
            if d.values.get(f"implausible_stamps {topic}") != n:
                if f"implausible_stamps {topic}" not in d.values:
                    d.problem(WARN, f"{topic}: stamps more than {FUTURE_S:g} s ahead of the "
                              "clock logged at receive time, not counted as progress")
                d.set(f"implausible_stamps {topic}", n)
        d.set("bytes", rec.bytes)
        d.set("topics", len(rec.stats))
        if rec.progress_ns is not None:
            d.set("progress_s", f"{rec.progress_ns * 1e-9:.4f}")
            lag = self.get_clock().now().nanoseconds - rec.progress_ns
            d.set("lag_behind_plant_s", f"{max(lag, 0) * 1e-9:.4f}")

    def close(self) -> None:
        """Close the bag properly (MCAP summary, metadata.yaml); called by the node runner."""
        if self._closed:
            return
        self._closed = True
        self.recording.close()
        self._progress_file.close()
        print(self.recording.summary(), flush=True)


main = main_for(BagRecorderNode, HELP)
