"""Plumbing shared by the nodes: parameter descriptors, stamps, diagnostics, main idiom.

Only node modules import this (it imports rclpy); the cores stay free of ROS.
"""

import math
from typing import Callable, Optional

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Lockstep traffic must not be lost: reliable, and deep enough for a burst.
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
NANOSECONDS = 1_000_000_000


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


def ns_to_stamp(ns: int) -> Time:
    """builtin_interfaces/Time of nanoseconds."""
    return Time(sec=int(ns // NANOSECONDS), nanosec=int(ns % NANOSECONDS))


def all_finite(values) -> bool:
    """Whether every value is a finite number."""
    return all(math.isfinite(v) for v in values)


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
    whatever order they arrive in.
    """

    def __init__(self, names: tuple, callback: Callable[[int, dict], None]) -> None:
        self.names = tuple(names)
        self.callback = callback
        self.latest = {}
        self.last_fired_ns: Optional[int] = None

    def put(self, name: str, stamp_ns: int, message) -> None:
        """Store a message; fire the callback when all inputs share its stamp."""
        self.latest[name] = (stamp_ns, message)
        if len(self.latest) < len(self.names):
            return
        stamps = {s for s, _ in self.latest.values()}
        if len(stamps) == 1 and stamp_ns != self.last_fired_ns:
            self.last_fired_ns = stamp_ns
            self.callback(stamp_ns, {k: m for k, (_, m) in self.latest.items()})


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
