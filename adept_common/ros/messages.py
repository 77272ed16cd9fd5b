"""Message decoding and stamping shared by the nodes: joint states, wrenches, poses, stamps.

Lockstep topics arrive as CDR bytes in fixed layouts (fast_cdr); anything else (another
name order, a foreign publisher) is deserialized and validated here, once for every node.
"""

import functools
import math
from typing import Optional

from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from adept_common.frames import BASE_FRAME
from adept_common.robot import JOINT_NAMES
from adept_common.ros.fast_cdr import FixedLayout
from adept_common.small_vectors import finite_array
from adept_common.timebase import NANOSECONDS, split_ns


def stamp_to_ns(stamp: Time) -> int:
    """Nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * NANOSECONDS + int(stamp.nanosec)


def set_header(msg, stamp_ns: int, frame_id: str = BASE_FRAME) -> None:
    """Stamp a message with a header (sim time in ns) and a frame id."""
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = split_ns(stamp_ns)


def yaw_of(quaternion) -> float:
    """Rotation about z of an xyzw quaternion (the SCARA's only rotation)."""
    q = quaternion
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def set_yaw(quaternion, yaw: float) -> None:
    """Write a rotation about z into an xyzw quaternion message."""
    quaternion.x = quaternion.y = 0.0
    quaternion.z, quaternion.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)


@functools.lru_cache(maxsize=32)
def joint_order(names: tuple) -> Optional[list]:
    """Return the indices that put joint names in joint1..joint4 order (None: not those)."""
    if len(names) != len(JOINT_NAMES) or sorted(names) != sorted(JOINT_NAMES):
        return None
    return [names.index(name) for name in JOINT_NAMES]


def arm_values(names, values) -> Optional[np.ndarray]:
    """Return joint1..joint4 values of a JointState field, finite (None: malformed)."""
    order = joint_order(tuple(names))
    if order is None or len(values) != len(JOINT_NAMES):
        return None
    array = np.asarray(values, dtype=float)[order]
    return array if finite_array(array) else None


def parse_joint_state(layout: FixedLayout, data: bytes, fields: tuple) -> Optional[tuple]:
    """Return (stamp_ns, {field: joint1..joint4 values}) of a raw JointState, None if bad.

    The lockstep layout is decoded directly (fast_cdr); anything else (other name order,
    extra fields) is deserialized and reordered.
    """
    fast = layout.decode(data)
    if fast is not None:
        stamp_ns, blocks = fast
        values = {name: blocks[name] for name in fields}
    else:
        try:
            msg = deserialize_message(data, JointState)
        except Exception:                          # noqa: B902 - malformed bytes
            return None
        stamp_ns = stamp_to_ns(msg.header.stamp)
        values = {name: arm_values(msg.name, getattr(msg, name)) for name in fields}
        if any(v is None for v in values.values()):
            return None
    if not all(finite_array(v) for v in values.values()):
        return None
    return stamp_ns, values


def decode_wrench(layouts: dict, data: bytes) -> Optional[tuple]:
    """Return (stamp_ns, force and torque (6), frame id) of a raw WrenchStamped.

    layouts maps frame ids to their fixed layouts, tried first; any other message is
    deserialized. None when the bytes are not a WrenchStamped. Values may be non-finite.
    """
    for frame, layout in layouts.items():
        fast = layout.decode(data)
        if fast is not None:
            return fast[0], fast[1]['wrench'], frame
    try:
        msg = deserialize_message(data, WrenchStamped)
    except Exception:                              # noqa: B902 - malformed bytes
        return None
    f, t = msg.wrench.force, msg.wrench.torque
    return (stamp_to_ns(msg.header.stamp), np.array([f.x, f.y, f.z, t.x, t.y, t.z]),
            msg.header.frame_id)


def parse_wrench(layout: FixedLayout, data: bytes) -> Optional[tuple]:
    """Return (stamp_ns, force and torque) of a raw WrenchStamped, None if not finite."""
    decoded = decode_wrench({'': layout}, data)
    if decoded is None or not finite_array(decoded[1]):
        return None
    return decoded[0], decoded[1]
