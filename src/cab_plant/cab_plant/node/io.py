"""plant_node's messages: the nine outgoing messages of a step, and checks of incoming ones.

The outgoing messages are CDR templates built once (`cdr`) and published as bytes;
a step writes only stamps and values into them.
"""

import math
import sys

from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from cab_plant.node.cdr import ClockCdr, ImuCdr, JointStateCdr, stamp_bytes
from cab_plant.params import IMUS, STATE_FRAME
from cabrig_common import names, qos
from cabrig_common.plausibility import LIMITS


class InvalidInput(ValueError):
    """A received message that must not be used; `reason` is a short counter key."""

    def __init__(self, reason: str, text: str):
        super().__init__(text)
        self.reason = reason


class JointReader:
    """Checks fields of incoming JointStates for a fixed list of joint names.

    `read(msg)` returns one sequence of floats per field in `fields` (the message's own, or a
    tuple when reordered), ordered like `joint_names`,
    or raises InvalidInput with reason `unknown_names` (names missing, extra, unknown or
    repeated), `wrong_length` (not one value per name), `not_finite` (NaN or inf) or
    `out_of_range` (beyond cabrig_common.plausibility.LIMITS of the field's `kinds` entry). The
    names may come in any order; the usual case (exactly the expected order) takes the fast path.
    """

    def __init__(self, joint_names, fields: tuple[str, ...], kinds: tuple[str, ...] | None = None):
        self.names = tuple(joint_names)
        self._sorted = sorted(self.names)
        self.fields = fields
        big = sys.float_info.max  # no kinds: finite only
        self._limits = tuple(LIMITS[k] for k in kinds) if kinds else (big,) * len(fields)

    def read(self, msg) -> tuple[tuple[float, ...], ...]:
        got = msg.name
        order = None
        if got != self.names:
            if sorted(got) != self._sorted or len(set(got)) != len(got):
                raise InvalidInput("unknown_names",
                                   f"joint names {list(got)} are not {list(self.names)}")
            order = [got.index(n) for n in self.names]
        out = []
        for field, lim in zip(self.fields, self._limits, strict=True):
            values = getattr(msg, field)
            if len(values) != len(self.names):
                raise InvalidInput(
                    "wrong_length", f"{field} has {len(values)} values for {len(self.names)} names"
                )
            if order is not None:
                values = tuple(values[i] for i in order)
            if not all(-lim <= v <= lim for v in values):  # False for NaN too
                if not all(map(math.isfinite, values)):
                    bad = [n for n, v in zip(self.names, values, strict=True)
                           if not math.isfinite(v)]
                    raise InvalidInput("not_finite", f"{field} is not finite for {bad}")
                raise InvalidInput("out_of_range", f"{field} {list(values)} beyond +-{lim:g}")
            out.append(values)
        return tuple(out)


class PlantPublisher:
    """Publishes one step of the plant (a SensorFrame), all with the same stamp: `/clock`
    (lockstep only), `/cab/suspension/state` (early, so that the controllers' answer overlaps
    the rest), the five IMUs, `/cab/damper/applied` and `/cab/end_stops`.

    `imu_covariance` maps each model IMU key to {"orientation", "angular_velocity",
    "linear_acceleration": 9 values, row-major 3x3}.
    """

    def __init__(self, node, with_clock: bool, imu_covariance: dict):
        self._clock = None
        if with_clock:
            self._clock_msg = ClockCdr()
            self._clock = node.create_publisher(Clock, names.CLOCK, qos.STREAM)
        self._imus = []
        for key, (topic, frame_id) in IMUS.items():
            msg = ImuCdr(frame_id, imu_covariance[key])
            self._imus.append((key, msg, node.create_publisher(Imu, topic, qos.STREAM)))
        all3 = ("position", "velocity", "effort")
        self._applied = JointStateCdr(STATE_FRAME, names.CORNERS, all3)
        self._stops = JointStateCdr(STATE_FRAME, names.CORNERS, ("effort",))
        self._state = JointStateCdr(STATE_FRAME, names.STATE_NAMES, ("position", "velocity"))
        self._applied_pub = node.create_publisher(JointState, names.DAMPER_APPLIED, qos.STREAM)
        self._stops_pub = node.create_publisher(JointState, names.END_STOPS, qos.STREAM)
        self.state_pub = node.create_publisher(JointState, names.STATE, qos.STREAM)

    def unmatched(self, node) -> list[str]:
        """Subscriptions the ROS graph shows that a publisher of the step has not matched yet:
        a step published now would not reach them (a writer sends to the readers it matched;
        under load that can lag the graph and the subscriber's own side)."""
        pubs = [self._clock, self.state_pub, self._applied_pub, self._stops_pub,
                *(pub for _, _, pub in self._imus)]
        out = []
        for pub in filter(None, pubs):
            n = node.count_subscribers(pub.topic_name) - pub.get_subscription_count()
            if n > 0:
                out.append(f"{n} subscriber(s) of {pub.topic_name} to match")
        return out

    def publish(self, frame, stamp_ns: int) -> None:
        """Stamp every message with `stamp_ns`, fill it from `frame` and publish it."""
        stamp = stamp_bytes(stamp_ns)
        if self._clock is not None:
            m = self._clock_msg
            m.parts[m.stamp] = stamp
            self._clock.publish(m.data())
        m = self._state
        p, i = m.parts, m.values
        p[m.stamp] = stamp
        p[i["position"]] = frame.upper_z.tobytes() + frame.lower_z.tobytes()
        p[i["velocity"]] = frame.upper_v.tobytes() + frame.lower_v.tobytes()
        self.state_pub.publish(m.data())
        imu = frame.imu
        for key, m, pub in self._imus:
            s = imu[key]
            p = m.parts
            p[m.stamp] = stamp
            p[m.orientation] = s.orientation.tobytes()
            p[m.angular_velocity] = s.angular_velocity.tobytes()
            p[m.linear_acceleration] = s.linear_acceleration.tobytes()
            pub.publish(m.data())
        m = self._applied
        p, i = m.parts, m.values
        p[m.stamp] = stamp
        p[i["position"]] = frame.stroke.tobytes()
        p[i["velocity"]] = frame.rel_v.tobytes()
        p[i["effort"]] = frame.damper_force.tobytes()
        self._applied_pub.publish(m.data())
        m = self._stops
        m.parts[m.stamp] = stamp
        m.parts[m.values["effort"]] = frame.end_stop_force.tobytes()
        self._stops_pub.publish(m.data())
