"""Intra-process delivery of the lockstep topics when the graph's nodes share one process.

`bringup --single-process` runs every node in one process on one EventsExecutor. Through the
middleware, each lockstep message there is still written to a DDS writer and read back, and
each reading is an executor event: 4 messages and 7 readings per 1 ms step
(/joint_states to ft_sensor, nac_controller and assembly_supervisor; /ft_sensor/raw to
ft_sensor; /ft_sensor/wrench to nac_controller and assembly_supervisor; /joint_commands to
adept_sim). Like rclcpp's intra-process communication, an IntraProcessBus hands the
publisher's CDR bytes straight to the subscribers' callbacks in this process, and writes to
the middleware only while a subscriber outside the bus is matched (a recorder, `ros2 topic
echo`, a test's client), so every outside reader still gets every message.

Delivery is deferred, never nested inside publish(): a task on the executor drains the
queue in publication order, what the callbacks post included, up to MESSAGES_PER_EVENT
messages (one lockstep step's four: the state and raw wrench a step published, the wrench
it produced, the command), then hands the executor back, so services, parameters, timers,
/clock and the supervisor's commands are served every step and the chain cannot recurse
(one task per generation of the chain cost 3 tasks per step, 5% of the step in rclpy's
Task). One task for a whole chain: a coroutine that yields after each step, which the
executor resumes behind the events that came in meanwhile (a new rclpy Task per step cost
9.5 against 4.6 us per step). A task, not a timer: a timer of period 0, reset per
generation, starved the EventsExecutor's other timers (a 10 Hz wall timer fired 7 times in
6 s; the diagnostics and watchdogs run on such timers). Order is deterministic: per
topic, subscribers in the order they subscribed.

What differs from the middleware (README "Single process"): the nodes' subscriptions to the
bus topics are not endpoints of the ROS graph (`ros2 topic info` counts the outside readers
only), and a publisher outside the process on a bus topic is not heard by the graph's nodes
(lockstep admits one publisher per lockstep topic anyway).
"""

from collections import deque
import copy
import types
from typing import Callable

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import QoSPolicyKind
from rclpy.qos_overriding_options import InvalidQosOverridesError, QoSOverridingOptions
from rclpy.serialization import serialize_message

from adept_common.ros.qos import LOCKSTEP_PUB_QOS, LOOP_READER_QOS

# The topics the bus carries: every 1 kHz message of the lockstep chain.
BUS_TOPICS = ('/joint_states', '/ft_sensor/raw', '/ft_sensor/wrench', '/joint_commands')
# Messages delivered per executor event: a lockstep step publishes one on each bus topic.
MESSAGES_PER_EVENT = len(BUS_TOPICS)


@types.coroutine
def _next_event():
    """Suspend a coroutine task once: the executor resumes it in a later event."""
    yield


class IntraProcessBus:
    """Subscribers by topic, a queue of (topic, bytes), and the executor task that drains it."""

    def __init__(self) -> None:
        self._subscribers = {}
        self._queue = deque()
        self._executor = None
        self._scheduled = False
        self.delivered = 0            # callbacks run (diagnostics, tests)
        self.failure = None           # the exception a callback raised: the bus stopped

    def attach(self, executor) -> None:
        """Drain on this executor (the one spinning every node of the bus)."""
        if self._executor is not None:
            raise RuntimeError('the intra-process bus is already attached to an executor')
        self._executor = executor
        if self._queue:
            self._schedule()

    def subscribe(self, topic: str, callback: Callable[[bytes], None]) -> None:
        """Add a raw (bytes) callback for topic."""
        self._subscribers.setdefault(topic, []).append(callback)

    def subscribers(self, topic: str) -> int:
        """How many callbacks take topic on the bus."""
        return len(self._subscribers.get(topic, ()))

    def post(self, topic: str, data: bytes) -> None:
        """Queue data for topic's subscribers; a later executor event delivers it."""
        if topic not in self._subscribers:
            return
        self._queue.append((topic, data))
        if not self._scheduled and self._executor is not None:
            self._schedule()

    def _schedule(self) -> None:
        self._scheduled = True
        self._executor.create_task(self._drain)

    async def _drain(self) -> None:
        self._scheduled = True             # posts during the drain join it
        while self._deliver_step():
            await _next_event()
        if self.failure is None:
            self._scheduled = False
        # else: stays scheduled, nothing more is delivered

    def _deliver_step(self) -> bool:
        """Deliver up to one step's messages; whether more wait (and nothing failed)."""
        queue, subscribers = self._queue, self._subscribers
        try:
            for _ in range(MESSAGES_PER_EVENT):
                if not queue:
                    break
                topic, data = queue.popleft()
                for callback in subscribers[topic]:
                    callback(data)
                    self.delivered += 1
        except Exception as error:         # noqa: B902 - raised again by raise_failure()
            # An exception leaving an EventsExecutor task crashes the process (SIGSEGV in
            # this rclpy); a subscription's callback would raise out of spin_once instead.
            self.failure = error
            queue.clear()
            return False
        return bool(queue)

    def raise_failure(self) -> None:
        """Raise the exception a callback raised on the bus, if one did (the spin loop's)."""
        if self.failure is not None:
            raise self.failure


class RawPublisher:
    """An rclpy publisher of CDR bytes that calls its handle directly.

    rclpy's Publisher.publish and get_subscription_count enter the handle's context and
    check the message's type on every call: 1.7 us for a subscription count where the
    handle's own method takes 0.4 (this machine). A lockstep node publishes and counts
    several times per 1 kHz step. Single-threaded executors only (the context guards
    against a destruction from another thread); a destroyed publisher raises RCLError.
    Message objects still go through rclpy's publish (its type check).
    """

    def __init__(self, publisher) -> None:
        self.publisher = publisher
        self.topic_name = publisher.topic_name
        handle = publisher.handle
        self.get_subscription_count = handle.get_subscription_count
        self._publish_raw = handle.publish_raw

    def publish(self, msg) -> None:
        """Publish CDR bytes, or a message of the publisher's type."""
        if isinstance(msg, bytes):
            self._publish_raw(msg)
        else:
            self.publisher.publish(msg)


class BusPublisher:
    """A lockstep publisher: the bus's subscribers always, the middleware's when matched."""

    def __init__(self, node: Node, msg_type, topic: str, bus: IntraProcessBus) -> None:
        self._publisher = RawPublisher(node.create_publisher(msg_type, topic, LOCKSTEP_PUB_QOS))
        self._bus = bus
        self.topic_name = topic

    def publish(self, msg) -> None:
        """Publish CDR bytes (a message object is serialized once for the bus)."""
        data = msg if isinstance(msg, (bytes, bytearray)) else serialize_message(msg)
        self._bus.post(self.topic_name, data)
        if self._publisher.get_subscription_count():
            self._publisher.publish(data)

    def get_subscription_count(self) -> int:
        """Readers of this topic: on the bus and through the middleware."""
        return self._bus.subscribers(self.topic_name) + self._publisher.get_subscription_count()


def lockstep_publisher(node: Node, msg_type, topic: str, bus: IntraProcessBus = None):
    """Create a publisher of a 1 kHz topic: on the bus when there is one that carries it.

    Otherwise a RawPublisher on the middleware (lockstep QoS).
    """
    if bus is not None and topic in BUS_TOPICS:
        return BusPublisher(node, msg_type, topic, bus)
    return RawPublisher(node.create_publisher(msg_type, topic, LOCKSTEP_PUB_QOS))


# The values qos_overrides.<lockstep topic>.subscription.reliability takes.
READER_RELIABILITIES = ('best_effort', 'reliable', 'system_default', 'best_available')


def _known_reliability(qos) -> SetParametersResult:
    """QoS-override check: a reliability ROS names (rclpy's own lookup also admits unknown)."""
    return SetParametersResult(successful=qos.reliability.name.lower() in READER_RELIABILITIES)


def lockstep_subscription(node: Node, msg_type, topic: str, callback: Callable[[bytes], None],
                          bus: IntraProcessBus = None) -> None:
    """Take a lockstep topic as CDR bytes: from the bus when the node has one, else DDS.

    Through DDS the reader is best effort (LOOP_READER_QOS); the read-only parameter
    qos_overrides.<topic>.subscription.reliability (ROS 2's QoS overrides) makes it
    reliable, e.g. for a graph across hosts. A value not in READER_RELIABILITIES is a
    ValueError (a start-up error that names it).
    """
    if bus is not None and topic in BUS_TOPICS:
        bus.subscribe(topic, callback)
        return
    name = f'qos_overrides.{topic}.subscription.reliability'
    overrides = QoSOverridingOptions([QoSPolicyKind.RELIABILITY], callback=_known_reliability)
    try:
        # A copy: rclpy writes the overrides into the profile it is given.
        node.create_subscription(msg_type, topic, callback, copy.copy(LOOP_READER_QOS),
                                 raw=True, qos_overriding_options=overrides)
    except (RuntimeError, InvalidQosOverridesError) as error:
        value = node.get_parameter(name).value if node.has_parameter(name) else None
        if value is None or str(value).lower() in READER_RELIABILITIES:
            raise                               # not the override's value: another failure
        raise ValueError(f"{name} must be one of {', '.join(READER_RELIABILITIES)}; got "
                         f"'{value}'") from error
