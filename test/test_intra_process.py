"""The intra-process bus of --single-process: deferred, ordered, outside readers still served."""

import re
import time

from geometry_msgs.msg import WrenchStamped
import pytest
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from adept_common.ros.intra_process import (BusPublisher, IntraProcessBus, lockstep_publisher,
                                            lockstep_subscription, RawPublisher)
from adept_common.ros.qos import LOCKSTEP_QOS, LOOP_READER_QOS

pytestmark = pytest.mark.unit


@pytest.fixture
def graph(ros):
    """A node, an executor spinning it and a bus attached to the executor."""
    node = rclpy.create_node('bus_test')
    executor = EventsExecutor()
    executor.add_node(node)
    bus = IntraProcessBus()
    bus.attach(executor)
    yield node, bus, executor
    executor.remove_node(node)
    node.destroy_node()


def spin_until(executor, condition, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return condition()


def test_a_post_is_delivered_by_the_executor_not_inside_the_call(graph):
    node, bus, executor = graph
    got = []
    bus.subscribe('/joint_states', got.append)
    bus.post('/joint_states', b'one')
    assert got == []
    assert spin_until(executor, lambda: got == [b'one'])


def test_subscribers_get_each_message_in_order_and_one_event_delivers_one_step(graph):
    node, bus, executor = graph
    log = []
    bus.subscribe('/joint_states', lambda data: log.append(('first', data)))
    bus.subscribe('/joint_states', lambda data: log.append(('second', data)))

    def command(data):
        log.append(('sim', data))
        bus.post('/joint_states', b'next state')   # the next step's chain

    def sensor(data):
        log.append(('sensor', data))
        bus.post('/ft_sensor/wrench', b'wrench of ' + data)
    bus.subscribe('/ft_sensor/raw', sensor)
    bus.subscribe('/ft_sensor/wrench', lambda data: (log.append(('controller', data)),
                                                     bus.post('/joint_commands', b'command')))
    bus.subscribe('/joint_commands', command)
    bus.post('/joint_states', b's1')
    bus.post('/ft_sensor/raw', b'r1')
    executor.spin_once(timeout_sec=1.0)
    # One event: the step's four messages in publication order, what they posted included;
    # the next step's state waits for the next event (the executor serves others between).
    assert log == [('first', b's1'), ('second', b's1'), ('sensor', b'r1'),
                   ('controller', b'wrench of r1'), ('sim', b'command')]
    assert bus.delivered == 5
    executor.spin_once(timeout_sec=1.0)
    assert log[5:] == [('first', b'next state'), ('second', b'next state')]


class CountingExecutor:
    """An executor's create_task, counted (the bus's only use of its executor)."""

    def __init__(self, executor) -> None:
        self.executor, self.tasks = executor, 0

    def create_task(self, *args, **kwargs):
        self.tasks += 1
        return self.executor.create_task(*args, **kwargs)


def test_a_chain_runs_in_one_task_resumed_behind_what_came_in_meanwhile(ros):
    node = rclpy.create_node('bus_task_test')
    executor = EventsExecutor()
    executor.add_node(node)
    counting = CountingExecutor(executor)
    bus = IntraProcessBus()
    bus.attach(counting)
    log = []

    def chain(data):                   # one message per link, ten links
        link = int(data)
        log.append(link)
        if link == 2:
            executor.create_task(lambda: log.append('other'))
        if link < 10:
            bus.post('/joint_states', b'%d' % (link + 1))
    bus.subscribe('/joint_states', chain)
    try:
        bus.post('/joint_states', b'1')
        assert spin_until(executor, lambda: len(log) == 11)
        # Four messages per event; the task created during the first event runs before the
        # drain resumes, and the whole chain took one task.
        assert log == [1, 2, 3, 4, 'other', 5, 6, 7, 8, 9, 10]
        assert counting.tasks == 1
        bus.post('/joint_states', b'10')          # the chain had ended: a new task
        assert spin_until(executor, lambda: len(log) == 12) and counting.tasks == 2
    finally:
        executor.remove_node(node)
        node.destroy_node()


def test_a_callbacks_exception_stops_the_bus_and_is_raised_to_the_spin_loop(graph):
    node, bus, executor = graph
    got = []

    def broken(data):
        raise ValueError('broken callback')
    bus.subscribe('/joint_states', broken)
    bus.subscribe('/ft_sensor/raw', got.append)
    bus.post('/joint_states', b'state')
    bus.post('/ft_sensor/raw', b'raw')
    executor.spin_once(timeout_sec=1.0)          # the process survives the task
    assert isinstance(bus.failure, ValueError) and got == []
    bus.post('/ft_sensor/raw', b'after')
    executor.spin_once(timeout_sec=0.1)
    assert got == []                             # stopped, as a node whose callback raised
    with pytest.raises(ValueError, match='broken callback'):
        bus.raise_failure()


def test_a_topic_nobody_takes_on_the_bus_is_not_queued(graph):
    node, bus, executor = graph
    bus.post('/joint_states', b'lost')     # like a middleware topic without readers
    got = []
    bus.subscribe('/joint_states', got.append)
    executor.spin_once(timeout_sec=0.1)
    assert got == [] and bus.delivered == 0


def test_the_bus_attaches_to_one_executor_only(graph):
    node, bus, executor = graph
    with pytest.raises(RuntimeError, match='already attached'):
        bus.attach(executor)


def test_draining_does_not_starve_the_executors_timers(graph):
    node, bus, executor = graph
    fires = []
    node.create_timer(0.05, lambda: fires.append(1),
                      clock=Clock(clock_type=ClockType.STEADY_TIME))

    def chain(data):                   # a lockstep chain that never rests
        bus.post('/joint_states', data)
    bus.subscribe('/joint_states', chain)
    bus.post('/joint_states', b'step')
    start = time.monotonic()
    while time.monotonic() - start < 1.0:
        executor.spin_once(timeout_sec=0.05)
    assert bus.delivered > 1000          # the chain ran all along
    assert len(fires) >= 15              # and the 20 Hz timer kept its pace (a timer-driven
    #                                      drain of period 0 let it fire about once a second)


def test_the_middleware_is_written_only_while_an_outside_reader_is_matched(graph):
    node, bus, executor = graph
    publisher = lockstep_publisher(node, JointState, '/joint_states', bus)
    assert isinstance(publisher, BusPublisher)
    written = []
    inner = publisher._publisher.publish
    publisher._publisher.publish = lambda data: (written.append(data), inner(data))
    on_bus = []
    lockstep_subscription(node, JointState, '/joint_states', on_bus.append, bus)
    # The bus subscriber is no middleware endpoint: nothing outside reads, nothing written.
    assert [s for s in node.subscriptions if s.topic_name == '/joint_states'] == []
    publisher.publish(b'\x00\x01\x00\x00first')
    assert spin_until(executor, lambda: len(on_bus) == 1)
    assert written == [] and publisher.get_subscription_count() == 1
    # An outside reader (a recorder, ros2 topic echo): every message reaches it as well.
    outside_node = rclpy.create_node('outside_reader')
    outside = []
    outside_node.create_subscription(JointState, '/joint_states', outside.append,
                                     QoSProfile(depth=10,
                                                reliability=ReliabilityPolicy.RELIABLE),
                                     raw=True)
    executor.add_node(outside_node)
    try:
        assert spin_until(executor, lambda: publisher._publisher.get_subscription_count() == 1)
        message = serialize_message(JointState(name=['joint1']))
        publisher.publish(message)
        assert spin_until(executor, lambda: len(on_bus) == 2 and len(outside) == 1)
        assert on_bus[1] == message and outside == [message] and written == [message]
        assert publisher.get_subscription_count() == 2
    finally:
        executor.remove_node(outside_node)
        outside_node.destroy_node()


def test_a_message_object_is_serialized_for_the_bus(graph):
    node, bus, executor = graph
    publisher = lockstep_publisher(node, JointState, '/joint_commands', bus)
    got = []
    bus.subscribe('/joint_commands', got.append)
    message = JointState(name=['joint1', 'joint2'], effort=[1.0, 2.0])
    publisher.publish(message)
    assert spin_until(executor, lambda: got)
    assert deserialize_message(got[0], JointState) == message


def test_without_a_bus_the_lockstep_topics_are_plain_middleware_endpoints(ros):
    node = rclpy.create_node('no_bus_test')
    try:
        publisher = lockstep_publisher(node, JointState, '/joint_states')
        assert not isinstance(publisher, BusPublisher)
        lockstep_subscription(node, JointState, '/joint_states', lambda data: None)
        assert [s.topic_name for s in node.subscriptions] == ['/joint_states']
        # A topic the bus does not carry stays on the middleware even with a bus.
        other = lockstep_publisher(node, JointState, '/nac/state', IntraProcessBus())
        assert not isinstance(other, BusPublisher)
    finally:
        node.destroy_node()


def test_the_loop_readers_are_best_effort_unless_a_qos_override_says_otherwise(ros):
    node = rclpy.create_node('loop_reader_test')
    writer = lockstep_publisher(node, JointState, '/joint_states')     # reliable, as the sim's
    executor = EventsExecutor()
    executor.add_node(node)
    got = []
    try:
        lockstep_subscription(node, JointState, '/joint_states', got.append)
        reader, = node.subscriptions
        assert reader.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        assert node.get_parameter('qos_overrides./joint_states.subscription.reliability'
                                  ).value == 'best_effort'
        assert spin_until(executor, lambda: writer.get_subscription_count() == 1)
        message = serialize_message(JointState(name=['joint1'], position=[0.25]))
        writer.publish(message)                  # a reliable writer reaches the reader
        assert spin_until(executor, lambda: got == [message])
    finally:
        executor.remove_node(node)
        node.destroy_node()
    name = 'qos_overrides./ft_sensor/wrench.subscription.reliability'
    node = rclpy.create_node('loop_reader_override', parameter_overrides=[
        Parameter(name, value='reliable')])
    try:
        lockstep_subscription(node, WrenchStamped, '/ft_sensor/wrench', lambda data: None)
        reader, = node.subscriptions
        assert reader.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        assert node.set_parameters([Parameter(name, value='best_effort')])[0].successful \
            is False                             # read-only, as ROS 2's QoS overrides are
    finally:
        node.destroy_node()
    assert LOOP_READER_QOS.reliability == ReliabilityPolicy.BEST_EFFORT   # not written into
    for wrong in ('sometimes', 'unknown'):
        node = rclpy.create_node('loop_reader_wrong', parameter_overrides=[
            Parameter(name, value=wrong)])
        try:
            expected = ('must be one of best_effort, reliable, system_default, best_available; '
                        f"got '{wrong}'")
            with pytest.raises(ValueError, match=re.escape(f'{name} {expected}')):
                lockstep_subscription(node, WrenchStamped, '/ft_sensor/wrench',
                                      lambda data: None)
            assert list(node.subscriptions) == []
        finally:
            node.destroy_node()


def test_a_raw_publisher_writes_bytes_and_messages_counts_readers_and_refuses_the_rest(graph):
    node, bus, executor = graph
    publisher = lockstep_publisher(node, JointState, '/nac/state', bus)   # not on the bus
    assert isinstance(publisher, RawPublisher) and publisher.get_subscription_count() == 0
    received = []
    node.create_subscription(JointState, '/nac/state', received.append, LOCKSTEP_QOS, raw=True)
    assert spin_until(executor, lambda: publisher.get_subscription_count() == 1)
    message = JointState(name=['joint1'], position=[0.5])
    data = serialize_message(message)
    publisher.publish(data)
    publisher.publish(message)                   # a message object: serialized by rclpy
    assert spin_until(executor, lambda: len(received) == 2)
    assert received[0] == data                   # the bytes as given
    assert deserialize_message(received[1], JointState) == message   # (padding unzeroed)
    for wrong in (bytearray(data), String(data='x')):     # what rclpy's publish refuses
        with pytest.raises(TypeError):
            publisher.publish(wrong)
    node.destroy_publisher(publisher.publisher)
    with pytest.raises(RCLError, match='publisher pointer is invalid'):   # no crash
        publisher.publish(data)
