"""Write a Recording as the node graph's bag: the same topics, types and CDR layouts as the
plant (cab_plant.plant_node_cdr templates), the controllers, the mux and the road rig publish,
log time = header stamp (the recorder's default), /cab/controller/active at the stamp of the
step the mux switched on. `comfort_eval report` and its plots read it like a recorded run."""

import struct

from cab_plant.params import IMUS, STATE_FRAME
from cab_plant.plant_node_cdr import ClockCdr, ImuCdr, JointStateCdr, stamp_bytes
from cab_plant.truck import imu_covariance
from cabrig_common import names as N
from comfort_eval.bagio import BagWriter

from .loop import Recording
from .topics import topic_fields

JOINT_STATE, IMU = "sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu"
_JOINTS = {N.STATE: N.STATE_NAMES, N.ROAD_POSTS: N.POST_NAMES, N.STEERING: N.STEERING_NAMES}
_FRAMES = {N.STATE: STATE_FRAME, N.DAMPER_APPLIED: STATE_FRAME, N.END_STOPS: STATE_FRAME}


def _string_cdr(text: str) -> bytes:
    data = text.encode() + b"\0"
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(data)) + data


def write_bag(rec: Recording, path) -> None:
    """Write `rec` as a rosbag2 (MCAP) bag into the new directory `path`."""
    fields = topic_fields(rec)
    imu_topics = {topic: key for key, (topic, _) in IMUS.items()}
    cov = imu_covariance(rec.case.sensor_noise)
    templates = {}
    for topic, values in fields.items():
        if topic in imu_topics:
            key = imu_topics[topic]
            templates[topic] = ImuCdr(IMUS[key][1], cov[key])
        else:
            templates[topic] = JointStateCdr(_FRAMES.get(topic, ""),
                                             _JOINTS.get(topic, N.CORNERS), tuple(values))
    clock = ClockCdr()
    active = dict(rec.active)
    with BagWriter(path, custom_data={"cabrig_engine": "offline", "case": rec.case.label}) as bag:
        bag.add_topic(N.CLOCK, "rosgraph_msgs/msg/Clock")
        bag.add_topic(N.CONTROLLER_ACTIVE, "std_msgs/msg/String")
        for topic in fields:
            bag.add_topic(topic, IMU if topic in imu_topics else JOINT_STATE)
        for k, stamp in enumerate(rec.stamps.tolist()):
            sb = stamp_bytes(stamp)
            clock.parts[clock.stamp] = sb
            bag.write(N.CLOCK, stamp, clock.data())
            if stamp in active:
                bag.write(N.CONTROLLER_ACTIVE, stamp, _string_cdr(active.pop(stamp)))
            for topic, values in fields.items():
                m = templates[topic]
                m.parts[m.stamp] = sb
                index = m.values if topic not in imu_topics else {
                    f: getattr(m, f) for f in values}
                for f, arr in values.items():
                    m.parts[index[f]] = arr[k].tobytes()
                bag.write(topic, stamp, m.data())
