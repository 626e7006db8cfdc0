"""rosbag2's `metadata.yaml` (version 9, as Jazzy writes it) and its QoS profiles."""

import os
from pathlib import Path

import yaml

from .errors import BagError, repair_hint

ROSBAG2_VERSION = 9
ROS_DISTRO = "jazzy"
METADATA_FILE = "metadata.yaml"
_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # rosbag2's "infinite" duration


def qos_dict(
    history: str = "unknown",
    depth: int = 0,
    reliability: str = "reliable",
    durability: str = "volatile",
    liveliness: str = "automatic",
    deadline: dict | None = None,
    lifespan: dict | None = None,
    liveliness_lease_duration: dict | None = None,
    avoid_ros_namespace_conventions: bool = False,
) -> dict:
    """One offered QoS profile as rosbag2 (metadata version 9) writes it.

    Policies are lower-case names (`keep_last`, `reliable`, `transient_local`, ...);
    durations are `{"sec", "nsec"}`, infinite by default. A publisher's discovered QoS has
    history `unknown` and depth 0 (DDS does not announce them).
    """
    return {
        "history": history,
        "depth": int(depth),
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(deadline or _INFINITE),
        "lifespan": dict(lifespan or _INFINITE),
        "liveliness": liveliness,
        "liveliness_lease_duration": dict(liveliness_lease_duration or _INFINITE),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def dump_yaml(data) -> str:
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False).strip()


def bag_metadata(file_name, topics, start_ns, end_ns, custom_data) -> dict:
    """rosbag2 Jazzy metadata.yaml (version 9); topics: (name, type, qos, hash, count)."""
    start = start_ns or 0
    duration = (end_ns - start_ns) if start_ns is not None else 0
    count = sum(t[4] for t in topics)
    return {
        "rosbag2_bagfile_information": {
            "version": ROSBAG2_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": name,
                        "type": type_,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": list(qos),
                        "type_description_hash": type_hash,
                    },
                    "message_count": n,
                }
                for name, type_, qos, type_hash, n in topics
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [file_name],
            "files": [
                {
                    "path": file_name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": count,
                }
            ],
            "custom_data": dict(custom_data) or None,
            "ros_distro": ROS_DISTRO,
        }
    }


def write_metadata(path: Path, info: dict):
    """Write `info` as `path`/metadata.yaml, atomically (tmp + rename)."""
    tmp = path / (METADATA_FILE + ".tmp")
    tmp.write_text(yaml.safe_dump(info, default_flow_style=False, sort_keys=False))
    os.replace(tmp, path / METADATA_FILE)


def read_metadata(path: Path) -> tuple[dict, Path]:
    """(`rosbag2_bagfile_information`, the MCAP file) of the bag directory `path`; BagError for
    anything but a one-file, uncompressed MCAP bag."""
    if not path.exists():
        raise BagError(f"{path}: no such bag directory")
    if path.is_file():
        raise BagError(f"{path}: is a file; a bag is the directory holding {METADATA_FILE} and "
                       "the .mcap")
    meta_path = path / METADATA_FILE
    if not meta_path.exists():
        hint = repair_hint(path) if any(path.glob("*.mcap")) else "not a bag"
        raise BagError(f"{meta_path}: missing (the recording was not closed properly?); {hint}")
    try:
        info = yaml.safe_load(meta_path.read_text())["rosbag2_bagfile_information"]
        files = info["relative_file_paths"]
        storage = info["storage_identifier"]
    except Exception as exc:  # malformed YAML or missing keys
        raise BagError(f"{meta_path}: not rosbag2 metadata ({exc!r})") from None
    if storage != "mcap":
        raise BagError(f"{meta_path}: storage {storage!r}; only mcap bags are supported")
    if info.get("compression_mode"):
        raise BagError(
            f"{meta_path}: file compression {info.get('compression_format')!r} "
            "is not supported (MCAP chunk compression is)"
        )
    if len(files) != 1:
        raise BagError(f"{meta_path}: {len(files)} storage files; split bags are not supported")
    mcap_path = path / files[0]
    if not mcap_path.exists():
        raise BagError(f"{mcap_path}: missing (listed in {meta_path})")
    return info, mcap_path
