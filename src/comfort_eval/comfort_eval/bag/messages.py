"""ROS message types and serialisation for bags: rosbags' Jazzy typestore (no rclpy)."""

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from .errors import BagError

_TYPESTORE = None


def typestore():
    """rosbags' ROS 2 Jazzy typestore (shared; types from bag schemas are added to it)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def ros_type_name(msg) -> str:
    """`pkg/msg/Type` of a rosbags or rclpy message object."""
    name = getattr(msg, "__msgtype__", None)
    if name:
        return name
    cls = type(msg)
    parts = cls.__module__.split(".")
    if len(parts) >= 2 and parts[1] in ("msg", "srv", "action"):
        return f"{parts[0]}/{parts[1]}/{cls.__name__}"
    raise BagError(f"{cls.__module__}.{cls.__name__} is not a ROS message")


def to_rosbags(msg, msgtype: str | None = None):
    """The rosbags message equal to `msg`: an rclpy message, or a rosbags one whose numeric
    sequences may be plain lists (rosbags' serializer needs numpy arrays)."""
    msgtype = msgtype or ros_type_name(msg)
    store = typestore()
    if msgtype not in store.types:
        raise BagError(f"unknown message type {msgtype!r} (not in rosbags' Jazzy typestore)")
    _, fields = store.fielddefs[msgtype]
    values = {}
    for fname, (kind, detail) in fields:
        value = getattr(msg, fname)
        kind = int(kind)
        if kind == 2:  # nested message
            values[fname] = to_rosbags(value, detail)
        elif kind in (3, 4):  # array or sequence
            (sub_kind, sub_detail), _ = detail
            if int(sub_kind) == 2:
                values[fname] = [to_rosbags(v, sub_detail) for v in value]
            elif sub_detail[0] == "string":
                values[fname] = [str(v) for v in value]
            else:
                values[fname] = np.asarray(value, dtype=_numpy_type(sub_detail[0]))
        else:
            values[fname] = value
    return store.types[msgtype](**values)


def _numpy_type(base: str) -> str:
    return {
        "float32": "float32",
        "float64": "float64",
        "bool": "bool",
        "byte": "uint8",
        "char": "uint8",
        "octet": "uint8",
    }.get(base, base)


def serialize(msg, msgtype: str | None = None) -> bytes:
    """CDR bytes of a rosbags or rclpy message (serialised by rosbags: no trailing bytes)."""
    msgtype = msgtype or ros_type_name(msg)
    return bytes(typestore().serialize_cdr(to_rosbags(msg, msgtype), msgtype))


def types_from_schema(schema) -> dict:
    """rosbags type definitions from a `ros2msg` schema (with its MSG: dependencies)."""
    text = schema.data.decode()
    types = {}
    sep = "=" * 80 + "\n"
    parts = text.split(sep)
    types.update(get_types_from_msg(parts[0], schema.name))
    for part in parts[1:]:
        head, _, body = part.partition("\n")
        name = head.removeprefix("MSG: ").strip()
        if "/msg/" not in name and name.count("/") == 1:
            name = name.replace("/", "/msg/")
        types.update(get_types_from_msg(body, name))
    return types
