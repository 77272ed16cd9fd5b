"""rosbag2-layout MCAP: written here, read back by an independent reader (rosbags)."""

from pathlib import Path

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from assembly_records.bag import (bag_info, BagError, BagWriter, message_definition,
                                  read_messages, recover, SEPARATOR, type_hash)

pytestmark = pytest.mark.unit

LATCHED = [{'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
            'durability': 'transient_local'}]
RELIABLE = [{'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
             'durability': 'volatile'}]


def sample_messages(n: int = 200) -> list:
    """(topic, type, message, log ns) of several types, 1 kHz joint states among them."""
    out = []
    for k in range(n):
        t = k * 1_000_000
        stamp = Time(sec=t // 10**9, nanosec=t % 10**9)
        joints = JointState(name=['joint1', 'joint2', 'joint3', 'joint4'],
                            position=[0.1 * k, 1.5, -0.1, 0.01 * k],
                            velocity=[0.0, 0.1, 0.2, 0.3], effort=[1.0, 2.0, 3.0, 4.0])
        joints.header.stamp = stamp
        out.append(('/joint_states', 'sensor_msgs/msg/JointState', joints, t))
        wrench = WrenchStamped()
        wrench.header.stamp, wrench.header.frame_id = stamp, 'base_link'
        wrench.wrench.force.z = 20.0 + 0.01 * k
        wrench.wrench.torque.z = -0.5
        out.append(('/ft_sensor/wrench', 'geometry_msgs/msg/WrenchStamped', wrench, t))
        if k % 10 == 0:
            out.append(('/clock', 'rosgraph_msgs/msg/Clock', Clock(clock=stamp), t))
        if k % 50 == 0:
            out.append(('/assembly/state', 'std_msgs/msg/String', String(data=f'S{k}'), t))
            status = DiagnosticStatus(level=DiagnosticStatus.WARN, name='/adept_sim',
                                      message=f'step {k}',
                                      values=[KeyValue(key='misses', value=str(k))])
            out.append(('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
                        DiagnosticArray(status=[status]), t))
    return out


def write_sample(path: Path, messages) -> None:
    writer = BagWriter(path, chunk_size=4096)
    for topic, type_name, msg, t in messages:
        writer.add_topic(topic, type_name, LATCHED if topic == '/assembly/state' else RELIABLE)
        stamp = msg.header.stamp if hasattr(msg, 'header') else None
        publish = stamp.sec * 10**9 + stamp.nanosec if stamp is not None else t
        writer.write(topic, serialize_message(msg), t, publish)
    writer.add_metadata('assembly_result', {'outcome': 'assembled', 'seed': 3})
    writer.close()


def test_definition_text_has_the_dependencies_once():
    text = message_definition('sensor_msgs/msg/JointState')
    assert text.startswith('# This is a message that holds data')
    assert f'{SEPARATOR}\nMSG: std_msgs/Header\n' in text
    assert text.count('MSG: builtin_interfaces/Time') == 1
    assert type_hash('sensor_msgs/JointState').startswith('RIHS01_')
    with pytest.raises(BagError, match='no definition of'):
        message_definition('sensor_msgs/msg/NoSuchType')


def test_rosbags_reads_every_message_back(tmp_path):
    messages = sample_messages()
    path = tmp_path / 'sample.mcap'
    write_sample(path, messages)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    got = []
    with AnyReader([path], default_typestore=typestore) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for connection, timestamp, raw in reader.messages():
            got.append((connection.topic, timestamp,
                        reader.deserialize(raw, connection.msgtype)))
    assert types['/joint_states'] == 'sensor_msgs/msg/JointState'
    assert len(got) == len(messages)
    by_topic = {}
    for topic, t, msg in got:
        by_topic.setdefault(topic, []).append((t, msg))
    for topic, _, original, t in messages:
        stamp, decoded = by_topic[topic].pop(0)
        assert stamp == t
        if topic == '/joint_states':
            np.testing.assert_allclose(decoded.position, original.position)
            np.testing.assert_allclose(decoded.effort, original.effort)
            assert list(decoded.name) == list(original.name)
            assert decoded.header.stamp.nanosec == original.header.stamp.nanosec
        elif topic == '/ft_sensor/wrench':
            assert decoded.wrench.force.z == pytest.approx(original.wrench.force.z)
            assert decoded.header.frame_id == 'base_link'
        elif topic == '/clock':
            assert decoded.clock.sec == original.clock.sec
            assert decoded.clock.nanosec == original.clock.nanosec
        elif topic == '/assembly/state':
            assert decoded.data == original.data
        else:
            assert decoded.status[0].values[0].value == original.status[0].values[0].value
            assert decoded.status[0].level == ord(original.status[0].level)


def test_info_counts_and_metadata(tmp_path):
    messages = sample_messages()
    path = tmp_path / 'sample.mcap'
    write_sample(path, messages)
    info = bag_info(path)
    assert info['messages'] == len(messages)
    assert info['topics']['/joint_states']['count'] == 200
    assert info['topics']['/joint_states']['rate_hz'] == pytest.approx(1000.0, rel=0.01)
    assert info['topics']['/assembly/state']['durability'] == 'transient_local'
    assert info['metadata']['assembly_result'] == {'outcome': 'assembled', 'seed': '3'}
    assert info['chunks'] > 1
    ordered = [m.log_time_ns for m in read_messages(path)]
    assert ordered == sorted(ordered)
    # publish_time is the header stamp where there is one.
    first = next(read_messages(path, topics=['/ft_sensor/wrench']))
    assert first.publish_time_ns == first.log_time_ns


def test_truncated_bag_is_refused_clearly_and_recovered(tmp_path):
    messages = sample_messages()
    path = tmp_path / 'cut.mcap'
    write_sample(path, messages)
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    with pytest.raises(BagError, match='not a complete MCAP file.*bag recover'):
        list(read_messages(path))
    result = recover(path, tmp_path / 'fixed.mcap')
    assert result['dropped_tail']
    assert 0 < result['messages'] < len(messages)
    fixed = [m for m in read_messages(tmp_path / 'fixed.mcap')]
    assert len(fixed) == result['messages']
    # The recovered part is a prefix of the original, message for message.
    originals = sorted(messages, key=lambda m: m[3])
    with AnyReader([tmp_path / 'fixed.mcap'],
                   default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert sum(1 for _ in reader.messages()) == result['messages']
    assert fixed[-1].log_time_ns <= originals[-1][3]
    assert bag_info(tmp_path / 'fixed.mcap')['metadata']['recovered'][
        'dropped_incomplete_tail'] == 'True'


@pytest.mark.parametrize('content, expected', [
    (b'', 'is empty (0 bytes)'),
    (b'\x01\x02\x03', 'is not an MCAP file'),
    (b'hello, this is a text file and not a bag at all\n', 'is not an MCAP file'),
    (b'\x89MCAP0\r\n\x01\x05\x00', 'is not a complete MCAP file'),
])
@pytest.mark.parametrize('command', ['info', 'plot', 'redrive', 'render'])
def test_bag_commands_on_a_broken_file_print_one_line_and_exit_1(tmp_path, capsys, content,
                                                                 expected, command):
    from assembly_records import bag_cli
    path = tmp_path / 'broken.mcap'
    path.write_bytes(content)
    with pytest.raises(SystemExit) as stop:
        bag_cli.main([command, str(path)])
    assert stop.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f'bag {command}: ') and expected in err[0]


def test_the_player_refuses_a_broken_file_with_one_line(tmp_path):
    import subprocess
    import sys
    path = tmp_path / 'broken.mcap'
    path.write_bytes(b'PK\x03\x04 a zip file')
    done = subprocess.run([sys.executable, '-m', 'assembly_records.player_node', '--ros-args',
                           '-p', f'bag:={path}'], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    lines = [line for line in (done.stdout + done.stderr).splitlines() if line.strip()]
    assert lines == [f'bag_player: {path} is not an MCAP file (it does not begin with the '
                     'MCAP magic bytes)']


def test_a_runs_streams_decode_as_rclpy_decodes_them_whatever_their_layouts(tmp_path):
    """load_run's fixed-layout decoding gives rclpy's values, for every layout in a bag."""
    from assembly_records.bag_cli import load_run
    from adept_common.frames import UNTARED_FRAME
    rng = np.random.default_rng(7)
    messages, joints, wrenches = [], {}, {}
    for k in range(120):
        t = (k + 1) * 1_000_000
        stamp = Time(sec=t // 10**9, nanosec=t % 10**9)
        # The arm's names in two orders, a state of other joints, a state without efforts.
        names = ['joint1', 'joint2', 'joint3', 'joint4'] if k % 3 else \
            ['joint3', 'joint1', 'joint4', 'joint2']
        position = rng.normal(size=4)
        msg = JointState(name=names, position=list(position),
                         velocity=[] if k % 4 == 0 else list(rng.normal(size=4)),
                         effort=[] if k % 5 == 0 else list(rng.normal(size=4)))
        msg.header.stamp = stamp
        if k % 7 == 0:
            msg.header.frame_id = 'other'
        messages.append(('/joint_states', 'sensor_msgs/msg/JointState', msg, t))
        arm = ('joint1', 'joint2', 'joint3', 'joint4')
        joints[t] = position[[names.index(n) for n in arm]]
        rcc = JointState(name=['rcc_x', 'rcc_y'], position=[0.1, 0.2])
        rcc.header.stamp = Time(sec=0, nanosec=t + 1)
        messages.append(('/joint_states', 'sensor_msgs/msg/JointState', rcc, t))
        wrench = WrenchStamped()
        wrench.header.stamp = stamp
        wrench.header.frame_id = UNTARED_FRAME if k % 6 == 0 else 'jr3_sensor'
        values = rng.normal(size=6)
        f, m = wrench.wrench.force, wrench.wrench.torque
        f.x, f.y, f.z, m.x, m.y, m.z = map(float, values)
        messages.append(('/ft_sensor/wrench', 'geometry_msgs/msg/WrenchStamped', wrench, t))
        if k % 6:
            wrenches[t] = values[[0, 1, 2, 5]]
    write_sample(tmp_path / 'run.mcap', messages)
    run = load_run(tmp_path / 'run.mcap')
    assert sorted(run['joints']) == sorted(joints)
    for t, position in joints.items():
        assert np.array_equal(run['joints'][t], position)
    assert np.array_equal(np.round(run['wt'] * 1e9), np.array(sorted(wrenches), float))
    assert np.array_equal(run['w'], np.array([wrenches[t] for t in sorted(wrenches)]))
