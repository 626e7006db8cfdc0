"""QoS profiles. In lockstep every topic of the loop is reliable: a lost sample stalls a step."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Streams of the control loop (state, commands, road, sensors): reliable, deep enough for the
# road rig's look-ahead and a recorder that lags a little.
STREAM = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=200,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# Latched state (the active controller): a late joiner gets the last value.
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
# Events and low-rate topics (select requests, diagnostics, progress).
EVENTS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# A stream published ahead of its use (the road rig's look-ahead): like STREAM, but transient
# local on both ends. A writer counts a reader as matched before the reader has matched it; what
# the writer sends in between, a volatile reader never gets, while a transient-local one gets
# the last 200 samples on matching (the plant's and the recorder's road subscriptions). A
# volatile road publisher does not match them (plant_node names it while it waits).
STREAM_HISTORY = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=200,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# s to wait, once a publisher sees its readers matched, before sending what they must not miss
# (plant_node's state 0, controller_select's first request): a writer counts a reader as matched
# before the reader has matched the writer, and what is sent in between a volatile reader loses.
MATCH_SETTLE_S = 0.5
