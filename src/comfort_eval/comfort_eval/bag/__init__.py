"""rosbag2 bags with MCAP storage: write, read, repair (pure Python, no rclpy).

A bag is a directory `DIR/` holding `metadata.yaml` (rosbag2 version 9, as Jazzy's rosbag2
writes it) and `DIR/<name>.mcap` (profile `ros2`, schemas `ros2msg`, channels `cdr` with the
channel metadata `offered_qos_profiles` and `topic_type_hash`, messages stored as CDR bytes).
Such bags open in `ros2 bag`, rosbags, the mcap libraries, Foxglove and PlotJuggler.

    with BagWriter("bags/run1") as bag:            # the directory must not exist or be empty
        bag.add_topic("/cab/suspension/state", "sensor_msgs/msg/JointState",
                      qos_profiles=[qos_dict(reliability="reliable", depth=200)],
                      type_hash="RIHS01_...")          # default: rosbags' Jazzy hash of the type
        bag.write("/cab/suspension/state", log_time_ns, cdr_bytes)      # bytes as received
        bag.write_message("/cab/suspension/state", log_time_ns, msg)    # rosbags or rclpy msg
    for topic, log_time_ns, msg in BagReader("bags/run1").messages():   # raw=True: CDR bytes
        ...
    print(repair("bags/run1"))                      # after the writer was killed

One job a module: `writer` (BagWriter), `reader` (BagReader), `chunks` (the MCAP records read
by hand, for speed: its docstring has the measurements), `metadata` (metadata.yaml, QoS
profiles), `messages` (rosbags' typestore, serialisation), `repair` and `repair_report`,
`progress` (the recorder's acknowledged progress beside the bag), `errors` (BagError).
"""

from .errors import BagError
from .messages import ros_type_name, serialize, to_rosbags, typestore
from .metadata import METADATA_FILE, qos_dict
from .progress import PROGRESS_FILE, ProgressFile, read_progress
from .reader import BagReader
from .repair import repair
from .repair_report import RepairReport
from .writer import CHUNK_BYTES, CHUNK_SPAN_NS, BagWriter

__all__ = [
    "CHUNK_BYTES",
    "CHUNK_SPAN_NS",
    "METADATA_FILE",
    "PROGRESS_FILE",
    "BagError",
    "BagReader",
    "BagWriter",
    "ProgressFile",
    "RepairReport",
    "qos_dict",
    "read_progress",
    "repair",
    "ros_type_name",
    "serialize",
    "to_rosbags",
    "typestore",
]
