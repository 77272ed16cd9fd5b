"""Plumbing shared by the nodes: parameter descriptors, stamps, diagnostics, main idiom.

Only node modules import this (it imports rclpy); the cores stay free of ROS.
"""

import functools
import math
from typing import Callable, Optional

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
import numpy as np
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from adept_nac.fast_cdr import FixedLayout, NANOSECONDS
from adept_nac.robot_model import JOINT_NAMES

# Lockstep traffic must not be lost: reliable, and deep enough for a burst.
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)


def describe(text: str, *, read_only: bool = False, low: float = None, high: float = None,
             integer: bool = False) -> ParameterDescriptor:
    """Build a ParameterDescriptor with a description and, for scalars, a range."""
    descriptor = ParameterDescriptor(description=text, read_only=read_only)
    if low is not None and high is not None:
        if integer:
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high),
                                                     step=1)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                                  to_value=float(high))]
    return descriptor


def stamp_to_ns(stamp: Time) -> int:
    """Nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * NANOSECONDS + int(stamp.nanosec)


def all_finite(values) -> bool:
    """Whether every value is a finite number."""
    return all(math.isfinite(v) for v in values)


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
    return array if np.isfinite(array).all() else None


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
        msg = deserialize_message(data, JointState)
        stamp_ns = stamp_to_ns(msg.header.stamp)
        values = {name: arm_values(msg.name, getattr(msg, name)) for name in fields}
        if any(v is None for v in values.values()):
            return None
    if not all(np.isfinite(v).all() for v in values.values()):
        return None
    return stamp_ns, values


def parse_wrench(layout: FixedLayout, data: bytes) -> Optional[tuple]:
    """Return (stamp_ns, force and torque) of a raw WrenchStamped, None if not finite."""
    fast = layout.decode(data)
    if fast is not None:
        stamp_ns, blocks = fast
        wrench = blocks['wrench']
    else:
        msg = deserialize_message(data, WrenchStamped)
        f, t = msg.wrench.force, msg.wrench.torque
        stamp_ns = stamp_to_ns(msg.header.stamp)
        wrench = np.array([f.x, f.y, f.z, t.x, t.y, t.z])
    return (stamp_ns, wrench) if np.isfinite(wrench).all() else None


def accept() -> SetParametersResult:
    """Return an accepting on-set-parameters result."""
    return SetParametersResult(successful=True)


def refuse(reason: str) -> SetParametersResult:
    """Return a refusing on-set-parameters result with its reason."""
    return SetParametersResult(successful=False, reason=reason)


def diagnostic_status(node: Node, *, level: bytes, message: str,
                      values: dict) -> DiagnosticStatus:
    """One DiagnosticStatus named after the node, with key/value pairs."""
    return DiagnosticStatus(level=level, name=node.get_fully_qualified_name(),
                            message=message, hardware_id='adept_one',
                            values=[KeyValue(key=str(k), value=str(v))
                                    for k, v in values.items()])


def publish_diagnostics(node: Node, publisher, status: DiagnosticStatus) -> None:
    """Publish one status on /diagnostics, stamped with the node's clock."""
    array = DiagnosticArray()
    array.header.stamp = node.get_clock().now().to_msg()
    array.status = [status]
    publisher.publish(array)


class StampSync:
    """Fire once per stamp when every input has delivered a message of that stamp.

    Lockstep determinism: a node that needs several topics of step k waits for all of them,
    whatever order they arrive in. When the producer offers step k again (it got no answer,
    e.g. the next node was not discovered yet), every input re-delivers stamp k and `repeat`
    is called instead: the node re-sends its answer without computing it again, so its state
    does not depend on how often a step was offered.
    """

    def __init__(self, names: tuple, callback: Callable[[int, dict], None],
                 repeat: Callable[[], None] = None) -> None:
        self.names = tuple(names)
        self.callback = callback
        self.repeat = repeat
        self.latest = {}
        self.fresh = set()
        self.last_fired_ns: Optional[int] = None

    def put(self, name: str, stamp_ns: int, message) -> None:
        """Store a message; fire (or repeat) when all inputs share its stamp."""
        self.latest[name] = (stamp_ns, message)
        self.fresh.add(name)
        if len(self.latest) < len(self.names):
            return
        if any(s != stamp_ns for s, _ in self.latest.values()):
            return
        if stamp_ns != self.last_fired_ns:
            self.last_fired_ns = stamp_ns
            self.fresh.clear()
            self.callback(stamp_ns, {k: m for k, (_, m) in self.latest.items()})
        elif len(self.fresh) == len(self.names):
            self.fresh.clear()
            if self.repeat is not None:
                self.repeat()


def spin_executor(executor, period_s: float = 0.1) -> None:
    """Spin until shutdown with spin_once.

    EventsExecutor.spin() of rclpy 7.1.6 busy-loops at 100% CPU, never fires timers and
    ignores shutdown (measured here); spin_once with a timeout does none of that.
    """
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=period_s)
    except RCLError:
        if rclpy.ok():
            raise           # a real failure; at shutdown the context is gone


def run_node(factory: Callable[[], Node], args=None,
             spin: Callable[[Node, object], None] = None) -> None:
    """Run a node the Jazzy way: init, create, spin an EventsExecutor, clean up in finally."""
    from rclpy.experimental import EventsExecutor
    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        executor = EventsExecutor()
        executor.add_node(node)
        if spin is None:
            spin_executor(executor)
        else:
            spin(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
