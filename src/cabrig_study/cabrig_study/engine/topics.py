"""A Recording as the node graph's topics: the decoded columns comfort_eval evaluates, and the
per-topic field arrays a bag of the run holds (JointState position/velocity/effort, Imu
fields), float64 as in the messages."""

import numpy as np

from cab_plant.params import IMUS
from cabrig_common import names as N
from comfort_eval.evaluate import evaluate_run, run_from_arrays

from .loop import Recording


def topic_fields(rec: Recording) -> dict:
    """{topic: {field: (K, n) array}} of every stamped topic the graph records; JointState
    fields position/velocity/effort, Imu fields orientation (x y z w), angular_velocity,
    linear_acceleration."""
    f = rec.frames
    out = {
        N.STATE: {"position": np.hstack([f["upper_z"], f["lower_z"]]),
                  "velocity": np.hstack([f["upper_v"], f["lower_v"]])},
        N.DAMPER_APPLIED: {"position": f["stroke"], "velocity": f["rel_v"],
                           "effort": f["damper_force"]},
        N.END_STOPS: {"effort": f["end_stop_force"]},
        N.DAMPER_COMMAND: {"effort": rec.damper_command},
        N.ROAD_POSTS: {"position": rec.posts[0], "velocity": rec.posts[1]},
        N.STEERING: {"position": rec.steering[:, None]},
        **{N.controller_command_topic(c): {"effort": cmd} for c, cmd in rec.commands.items()},
    }
    for key, (topic, _) in IMUS.items():
        acc, gyro, quat = f["imu"][key]
        out[topic] = {"orientation": quat, "angular_velocity": gyro, "linear_acceleration": acc}
    return out


def evaluate_recording(rec: Recording, bag: str, baseline_av: float | None = None) -> dict:
    """comfort_eval's `runs[]` record of the run, as `evaluate_bag` gives it for its bag."""
    stamps = rec.stamps
    decoded = {t: {"stamp_ns": stamps, **fields} for t, fields in topic_fields(rec).items()}
    return evaluate_run(run_from_arrays(bag, decoded, rec.active), baseline_av)
