"""bag_recorder in this process: topic selection, splitting, pause and resume, services."""

import os
import time

import pytest
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from assembly_records import bag_cli
from assembly_records.bag import bag_info, read_messages

pytestmark = pytest.mark.unit


def spin_until(executor, predicate, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
        if predicate():
            return True
    return False


def call(executor, node, name):
    client = node.create_client(Trigger, name)
    assert spin_until(executor, client.service_is_ready)
    future = client.call_async(Trigger.Request())
    assert spin_until(executor, future.done)
    return future.result()


def test_selection_split_pause_and_services(ros, tmp_path):
    from assembly_records.recorder_node import RecorderNode
    recorder = RecorderNode(parameter_overrides=[
        Parameter('output', value=str(tmp_path)), Parameter('name', value='sel'),
        Parameter('regex', value='/fast.*'), Parameter('exclude', value=['/fast_excluded']),
        Parameter('split_size_mb', value=0.05), Parameter('discovery_period_s', value=0.1)])
    source = Node('source')
    fast = source.create_publisher(JointState, '/fast_a', 100)
    excluded = source.create_publisher(JointState, '/fast_excluded', 100)
    other = source.create_publisher(String, '/slow', 10)
    executor = EventsExecutor()
    executor.add_node(recorder)
    executor.add_node(source)
    try:
        assert spin_until(executor, lambda: '/fast_a' in recorder.subscribed
                          and fast.get_subscription_count() > 0)
        assert '/fast_excluded' not in recorder.subscribed
        assert '/slow' not in recorder.subscribed

        def burst(first, count):
            for k in range(first, first + count):
                fast.publish(JointState(name=['j'], position=[float(k)] * 20))
                excluded.publish(JointState(name=['x']))
                other.publish(String(data='x'))
                executor.spin_once(timeout_sec=0.0)
            spin_until(executor, lambda: recorder.received['/fast_a'] >= first + count, 5.0)
        burst(0, 300)
        assert call(executor, source, '/bag_recorder/pause').success
        burst(300, 100)                               # dropped: paused
        assert call(executor, source, '/bag_recorder/resume').success
        burst(400, 300)
        assert call(executor, source, '/bag_recorder/stop').success
        assert not call(executor, source, '/bag_recorder/stop').success
        assert call(executor, source, '/bag_recorder/start').success
        burst(700, 10)
    finally:
        executor.shutdown()
        files = [tmp_path / os.path.basename(f) for f in recorder.files]   # in order
        recorder.destroy_node()                       # finishes the open file
        source.destroy_node()
    assert sorted(files) == sorted(tmp_path.glob('sel_*.mcap'))
    assert len(files) >= 3                             # split by size, then a new start
    values = []
    for path in files:
        info = bag_info(path)
        assert set(info['topics']) == {'/fast_a'}
        values += [m.data for m in read_messages(path)]
    from rclpy.serialization import deserialize_message
    positions = [deserialize_message(v, JointState).position[0] for v in values]
    assert positions == [float(k) for k in list(range(300)) + list(range(400, 710))]


def test_bag_info_prints_the_summary(tmp_path, capsys):
    from rclpy.serialization import serialize_message

    from assembly_records.bag import BagWriter
    path = tmp_path / 'info.mcap'
    writer = BagWriter(path)
    writer.add_topic('/fast_a', 'sensor_msgs/msg/JointState',
                     [{'reliability': 'reliable', 'durability': 'volatile'}])
    for k in range(5):
        writer.write('/fast_a', serialize_message(JointState(name=['j'], position=[k])),
                     k * 1_000_000)
    writer.close()
    with pytest.raises(SystemExit) as done:
        bag_cli.main(['info', str(path)])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert '/fast_a' in out and 'sensor_msgs/msg/JointState' in out
    assert 'reliable/volatile' in out and 'messages  5' in out


def test_bad_selection_is_refused(ros, tmp_path):
    from assembly_records.recorder_node import RecorderNode
    recorder = RecorderNode(parameter_overrides=[Parameter('output', value=str(tmp_path)),
                                                 Parameter('autostart', value=False)])
    try:
        result = recorder.set_parameters([Parameter('regex', value='([')])[0]
        assert not result.successful and result.reason.startswith('regex: bad regex')
        result = recorder.set_parameters([Parameter('split_size_mb', value=-1.0)])[0]
        assert not result.successful
    finally:
        recorder.destroy_node()
    assert not list(tmp_path.glob('*.mcap'))          # autostart false: no file


def test_an_assembly_file_waits_for_the_last_step_of_its_live_streams(ros, tmp_path,
                                                                      monkeypatch):
    """The result may be received before the same step's joint states (other processes)."""
    import json

    from rclpy.serialization import deserialize_message

    from assembly_records import recorder_node
    from assembly_records.recorder_node import RecorderNode
    monkeypatch.setattr(recorder_node, 'END_GRACE_S', 0.3)
    recorder = RecorderNode(parameter_overrides=[
        Parameter('output', value=str(tmp_path)), Parameter('per_assembly', value=True),
        Parameter('topics', value=['/js', '/assembly/result']),
        Parameter('discovery_period_s', value=0.1)])
    source = Node('source')
    joints = source.create_publisher(JointState, '/js', 100)
    results = source.create_publisher(String, '/assembly/result', 10)
    executor = EventsExecutor()
    executor.add_node(recorder)
    executor.add_node(source)

    def state(ms):
        msg = JointState(name=['j'], position=[float(ms)])
        msg.header.stamp.nanosec = ms * 1_000_000
        joints.publish(msg)
        assert spin_until(executor, lambda: recorder.received['/js'] == state.sent + 1)
        state.sent += 1
    state.sent = 0

    def result(seed, end_ms=None):
        count = recorder.received['/assembly/result']
        body = {'task': 'ring', 'seed': seed, 'outcome': None if end_ms is None else 'done'}
        if end_ms is not None:
            body['end_time_s'] = end_ms / 1000.0
        results.publish(String(data=json.dumps(body)))
        assert spin_until(executor, lambda: recorder.received['/assembly/result'] > count)

    try:
        assert spin_until(executor, lambda: set(recorder.subscribed) == {
            '/js', '/assembly/result'} and joints.get_subscription_count() > 0)
        result(1)
        for ms in range(1, 12):
            state(ms)
        result(1, end_ms=12)            # before the step it was decided on
        assert recorder.writer is not None
        state(12)                       # the end's step: written, and the file closes
        assert recorder.writer is None
        state(13)                       # between assemblies: not recorded
        result(2)
        for ms in range(20, 25):
            state(ms)
        result(2, end_ms=24)            # every step in: closes at once
        assert recorder.writer is None
        result(3)
        for ms in range(30, 35):
            state(ms)
        result(3, end_ms=36)            # the stream stops: closed after the grace
        assert recorder.writer is not None
        assert spin_until(executor, lambda: recorder.writer is None, 2.0)
    finally:
        executor.shutdown()
        files = [tmp_path / os.path.basename(f) for f in recorder.files]
        recorder.destroy_node()
        source.destroy_node()
    assert [f.name.split('_2')[0] for f in files] == ['ring_seed1', 'ring_seed2', 'ring_seed3']
    for path, steps in zip(files, (range(1, 13), range(20, 25), range(30, 35))):
        positions = [deserialize_message(m.data, JointState).position[0]
                     for m in read_messages(path, topics=['/js'])]
        assert positions == [float(ms) for ms in steps], path
        assert json.loads(bag_info(path)['metadata']['assembly_result']['seed']) > 0


def test_messages_before_the_first_clock_are_held_reported_then_written(ros, tmp_path):
    """On sim time nothing is written before a /clock; diagnostics say how much waits."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    from assembly_records.recorder_node import RecorderNode
    recorder = RecorderNode(parameter_overrides=[
        Parameter('output', value=str(tmp_path)), Parameter('name', value='held'),
        Parameter('use_sim_time', value=True), Parameter('topics', value=['/js', '/clock']),
        Parameter('discovery_period_s', value=0.1)])
    source = Node('source')
    joints = source.create_publisher(JointState, '/js', 100)
    clock = source.create_publisher(Clock, '/clock', 10)
    reports = []
    source.create_subscription(DiagnosticArray, '/diagnostics', lambda msg: reports.extend(
        {kv.key: kv.value for kv in s.values} for s in msg.status
        if s.name == '/bag_recorder'), 10)
    executor = EventsExecutor()
    executor.add_node(recorder)
    executor.add_node(source)
    try:
        assert spin_until(executor, lambda: '/js' in recorder.subscribed
                          and joints.get_subscription_count() > 0)
        for k in range(5):
            joints.publish(JointState(name=['j'], position=[float(k)]))
        assert spin_until(executor, lambda: recorder.received['/js'] == 5)
        assert recorder.written['/js'] == 0
        reports.clear()
        assert spin_until(executor, lambda: bool(reports), 3.0)
        assert reports[-1]['held_for_clock'] == '5' and reports[-1]['received'] == '5'
        assert reports[-1]['written'] == '0'
        assert spin_until(executor, lambda: '/clock' in recorder.subscribed
                          and clock.get_subscription_count() >= 2)   # its own and the raw
        msg = Clock()
        msg.clock.sec = 2
        clock.publish(msg)
        assert spin_until(executor, lambda: recorder.written['/js'] == 5)
        reports.clear()
        assert spin_until(executor, lambda: bool(reports), 3.0)
        assert reports[-1]['held_for_clock'] == '0'
    finally:
        executor.shutdown()
        files = [tmp_path / os.path.basename(f) for f in recorder.files]
        recorder.destroy_node()
        source.destroy_node()
    # Received "now" as far as the recording clock knows: at the first /clock's time.
    stamps = [m.log_time_ns for m in read_messages(files[0], topics=['/js'])]
    assert len(stamps) == 5 and all(2_000_000_000 <= t < 2_010_000_000 for t in stamps)
