"""plant_node's wire format: its outgoing messages as CDR templates, incoming JointStates.

Publishing a message object costs rclpy a Python-to-C conversion per field (about 20-30 us per
message here); publishing its serialized bytes (`Publisher.publish(bytes)`) about half. The
plant's messages have a fixed layout (fixed joint names and frame ids), so each is serialized
once into a template and each step replaces only the stamp's and the values' bytes; incoming
commands and road samples are decoded from their bytes. The layouts live in
`cabrig_common.cdr` (the one home of the wire format, tested against rclpy and rosbags);
these are the names the plant uses.
"""

from cabrig_common.cdr import (
    CdrMessage,
    CdrTemplate,
    ClockCdr,
    ImuCdr,
    JointStateCdr,
    JointStateData,
    JointStateParser,
    MalformedCdr,
    parse_joint_state,
    stamp_bytes,
)

__all__ = ["CdrMessage", "CdrTemplate", "ClockCdr", "ImuCdr", "JointStateCdr", "JointStateData",
           "JointStateParser", "MalformedCdr", "parse_joint_state", "stamp_bytes"]
