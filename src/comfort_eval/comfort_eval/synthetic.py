"""Synthetic rig bags from given signals (tests, benchmarks, demos), no rclpy.

`write_bag(path, signals, fs)` writes one message per topic and sample step, in step order,
stamped and logged at k / fs (as the plant does in lockstep), with `comfort_eval.bag.BagWriter`.
The CDR bytes come from `cabrig_common.cdr`'s templates (as the plant writes them).

signals: {topic: {field: array}}; IMU topics take `acc` (n, 3) and optionally `q` (n, 4: x, y,
z, w) and `gyro` (n, 3); JointState topics take `position`, `velocity`, `effort` (n, joints)
with the joint names of the design (`cabrig_common.names`); `/cab/controller/active` is given
separately as `switches=[(t_s, name), ...]`.
"""

import numpy as np

from cabrig_common import names as N
from cabrig_common.cdr import JOINT_FIELDS, ImuCdr, JointStateCdr, stamp_bytes, string_cdr

from .bag import BagWriter, qos_dict

JOINTS = {
    N.DAMPER_APPLIED: N.CORNERS,
    N.END_STOPS: N.CORNERS,
    N.DAMPER_COMMAND: N.CORNERS,
    N.STEERING: N.STEERING_NAMES,
    N.ROAD_POSTS: N.POST_NAMES,
    N.STATE: N.STATE_NAMES,
}
_IMU_FIELDS = {"q": ("orientation", 4, (0.0, 0.0, 0.0, 1.0)),
               "gyro": ("angular_velocity", 3, (0.0, 0.0, 0.0)),
               "acc": ("linear_acceleration", 3, None)}


def _type(topic: str) -> str:
    return "sensor_msgs/msg/JointState" if topic in JOINTS else "sensor_msgs/msg/Imu"


def _template(topic: str, fields: dict, n: int):
    """(the topic's CdrMessage, [(part index, (n, k) little-endian float64 rows)])."""
    if topic in JOINTS:
        joints = JOINTS[topic]
        m = JointStateCdr("", joints, tuple(f for f in JOINT_FIELDS if f in fields))
        want = {f: (m.values[f], len(joints)) for f in fields if f in JOINT_FIELDS}
    else:
        m = ImuCdr(topic.strip("/").replace("/", "_"))
        want = {}
        for f, (part, k, default) in _IMU_FIELDS.items():
            if f in fields:
                want[f] = (getattr(m, part), k)
            elif default is not None:
                m.parts[getattr(m, part)] = np.asarray(default, "<f8").tobytes()
    unknown = set(fields) - set(want)
    if unknown or (topic not in JOINTS and "acc" not in fields):
        raise ValueError(f"{topic}: fields {sorted(fields)}; valid: "
                         f"{list(JOINT_FIELDS) if topic in JOINTS else list(_IMU_FIELDS)}"
                         f"{'' if topic in JOINTS else ' (acc required)'}")
    rows = []
    for f, (index, k) in want.items():
        a = np.ascontiguousarray(fields[f], dtype="<f8")
        if a.shape != (n, k):
            raise ValueError(f"{topic}: {f} has shape {a.shape}, not ({n}, {k})")
        rows.append((index, a))
    return m, rows


def write_bag(path, signals, fs: float = 400.0, switches=(), t0_ns: int = 0,
              progress=None) -> int:
    """Write the bag; returns the number of messages. See the module docstring.

    `signals` is one dict of arrays or an iterable of such dicts (consecutive blocks of the
    same topics: a long bag in bounded memory). `progress(seconds_written)` is called after
    each block.
    """
    blocks = [signals] if isinstance(signals, dict) else signals
    dt_ns = round(1e9 / fs)
    count = 0
    k = 0
    pending = sorted((t0_ns + round(t * 1e9), name) for t, name in switches)
    bag = None
    try:
        for block in blocks:
            if bag is None:
                bag = BagWriter(path)
                for topic in block:
                    bag.add_topic(topic, _type(topic), [qos_dict(reliability="reliable")])
                if switches:
                    bag.add_topic(N.CONTROLLER_ACTIVE, "std_msgs/msg/String",
                                  [qos_dict(reliability="reliable", durability="transient_local")])
            lengths = {len(next(iter(f.values()))) for f in block.values()}
            if len(lengths) != 1:
                raise ValueError(f"signals of different lengths {sorted(lengths)}")
            n = lengths.pop()
            messages = [(topic, *_template(topic, fields, n)) for topic, fields in block.items()]
            for i in range(n):
                t = t0_ns + k * dt_ns
                while pending and pending[0][0] <= t:
                    ts, name = pending.pop(0)
                    bag.write(N.CONTROLLER_ACTIVE, ts, string_cdr(name))
                    count += 1
                stamp = stamp_bytes(t)
                for topic, m, rows in messages:
                    m.parts[m.stamp] = stamp
                    for index, a in rows:
                        m.parts[index] = a[i].tobytes()
                    bag.write(topic, t, m.data())
                    count += 1
                k += 1
            if progress:
                progress(k / fs)
    finally:
        if bag is not None:
            bag.close()
    return count
