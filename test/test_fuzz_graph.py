"""Every subscribed topic of the graph fuzzed with random, extreme and non-finite values
(hypothesis): no node crashes or stops reporting, and no NaN or out-of-limit effort leaves
the controller; then /joint_commands itself, with the world staying finite.
"""

import math
import time

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from adept_common.resources import share_file
from adept_common.robot import JOINT_NAMES
from adept_common.ros.qos import LATCHED_QOS, LOCKSTEP_QOS
from adept_nac.control import IdentifiedParams
from assembly_rigs.graph import GraphProcess, isolated_domain_id, make_client, wait_for

pytestmark = pytest.mark.graph

NODES = ('/adept_sim', '/ft_sensor', '/nac_controller', '/assembly_supervisor')
EXAMPLES = 400
LIMIT = IdentifiedParams.load(share_file('config/identified.yaml')).command_limit

numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0.0, -0.0, 1e308, -1e308, 5e-324, 1e9, -1e9]))
names = st.lists(st.one_of(st.sampled_from(JOINT_NAMES), st.text(max_size=8)), max_size=6)
texts = st.one_of(st.text(max_size=60), st.sampled_from([
    '', '{}', '[]', 'null', '{"name": "peg_in_hole"}', '{"name": "peg_in_hole", "seed": -1}',
    '{"name": "nope", "seed": 0}', '{"tripped": true}', '{"tripped": "yes", "cause": 3}',
    'nac', 'pd', 'ifc', '\u0000']))


def stamp(draw, msg) -> None:
    msg.header.stamp.sec = draw(st.integers(-2**31, 2**31 - 1))
    msg.header.stamp.nanosec = draw(st.integers(0, 10**9 - 1))
    frames = ['', 'base_link', 'jr3_sensor', 'untared', 'x' * 40]
    msg.header.frame_id = draw(st.sampled_from(frames))


def joint_state(draw):
    from sensor_msgs.msg import JointState
    msg = JointState()
    stamp(draw, msg)
    msg.name = draw(names)
    for field in ('position', 'velocity', 'effort'):
        setattr(msg, field, draw(st.lists(numbers, max_size=6)))
    return msg


def wrench(draw):
    from geometry_msgs.msg import WrenchStamped
    msg = WrenchStamped()
    stamp(draw, msg)
    for vector in (msg.wrench.force, msg.wrench.torque):
        vector.x, vector.y, vector.z = (draw(numbers) for _ in range(3))
    return msg


def pose(draw):
    from geometry_msgs.msg import PoseStamped
    msg = PoseStamped()
    stamp(draw, msg)
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = (draw(numbers) for _ in range(3))
    q.x, q.y, q.z, q.w = (draw(numbers) for _ in range(4))
    return msg


def twist(draw):
    from geometry_msgs.msg import TwistStamped
    msg = TwistStamped()
    stamp(draw, msg)
    for vector in (msg.twist.linear, msg.twist.angular):
        vector.x, vector.y, vector.z = (draw(numbers) for _ in range(3))
    return msg


def text(draw):
    from std_msgs.msg import String
    return String(data=draw(texts))


def flag(draw):
    from std_msgs.msg import Bool
    return Bool(data=draw(st.booleans()))


def clock(draw):
    from rosgraph_msgs.msg import Clock
    msg = Clock()
    msg.clock.sec = draw(st.integers(-2**31, 2**31 - 1))
    msg.clock.nanosec = draw(st.integers(0, 10**9 - 1))
    return msg


def diagnostics(draw):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    msg = DiagnosticArray()
    msg.status = [
        DiagnosticStatus(name=draw(st.sampled_from(['/nac_controller', '/x', ''])),
                         level=bytes([draw(st.integers(0, 255))]),
                         values=[KeyValue(key=draw(st.text(max_size=5)),
                                          value=draw(st.text(max_size=5)))])
        for _ in range(draw(st.integers(0, 3)))]
    return msg


# Every topic a node of the graph subscribes to, with the message maker and the QoS.
TOPICS = {
    '/joint_states': (joint_state, LOCKSTEP_QOS), '/ft_sensor/raw': (wrench, LOCKSTEP_QOS),
    '/ft_sensor/wrench': (wrench, LOCKSTEP_QOS), '/nac/attractor': (pose, 10),
    '/nac/attractor_velocity': (twist, 10), '/nac/force_command': (wrench, 10),
    '/nac/joint_target': (joint_state, 10), '/scene/task': (text, LATCHED_QOS),
    '/nac/mode': (text, LATCHED_QOS), '/adept_sim/gripper_closed': (flag, LATCHED_QOS),
    '/adept_sim/breakaway': (text, LATCHED_QOS), '/clock': (clock, 10),
    '/diagnostics': (diagnostics, 50),
}


def message_types() -> dict:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool, String
    return {joint_state: JointState, wrench: WrenchStamped, pose: PoseStamped,
            twist: TwistStamped, text: String, flag: Bool, clock: Clock,
            diagnostics: DiagnosticArray}


MESSAGE_TYPES = message_types()


@pytest.fixture(scope='module')
def fuzz_graph(tmp_path_factory):
    from sensor_msgs.msg import JointState
    domain = isolated_domain_id()
    log = tmp_path_factory.mktemp('fuzz') / 'graph.log'
    graph = GraphProcess(domain_id=domain, log_path=str(log))
    graph.log = log
    graph.start()
    client = make_client(domain, lockstep_topics=False)
    seen = {'commands': [], 'joints': []}
    client.create_subscription(JointState, '/joint_commands',
                               lambda m: seen['commands'].append(m), LOCKSTEP_QOS)
    client.create_subscription(JointState, '/joint_states',
                               lambda m: seen['joints'].append(m), LOCKSTEP_QOS)
    publishers = {topic: client.create_publisher(MESSAGE_TYPES[maker], topic, qos)
                  for topic, (maker, qos) in TOPICS.items()}
    publishers['/joint_commands'] = client.create_publisher(JointState, '/joint_commands',
                                                            LOCKSTEP_QOS)
    try:
        assert wait_for(lambda: all(n in client.diagnostics for n in NODES), client, 90.0), \
            sorted(client.diagnostics)
        yield graph, client, publishers, seen
    finally:
        client.close()
        graph.stop()


def drained(client) -> float:
    """Process what the fuzz left queued (old reports among it); return the wall time."""
    wait_for(lambda: False, client, 1.5)
    return time.monotonic()


def healthy(graph, client, since: float) -> bool:
    """bringup runs and every node reported on /diagnostics after `since` (wall)."""
    return graph.alive() and all(client.diagnostic_times.get(n, 0.0) > since for n in NODES)


def check_commands(messages) -> None:
    for msg in messages:
        effort = np.array(msg.effort, float)
        assert effort.shape == (4,) and np.all(np.isfinite(effort)), msg
        assert np.all(np.abs(effort) <= LIMIT + 1e-9), effort


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_fuzzing_every_subscribed_topic_crashes_nothing(fuzz_graph, data):
    graph, client, publishers, seen = fuzz_graph
    topic = data.draw(st.sampled_from(sorted(TOPICS)))
    maker, _ = TOPICS[topic]
    publishers[topic].publish(maker(data.draw))
    client.spin_once(0.0)


def test_after_the_fuzz_every_node_reports_and_the_commands_were_sane(fuzz_graph):
    graph, client, publishers, seen = fuzz_graph
    since = drained(client)
    assert wait_for(lambda: healthy(graph, client, since), client, 30.0), \
        (graph.alive(), {n: client.diagnostics.get(n, {}).get('_message') for n in NODES},
         graph.log.read_text()[-3000:])
    assert len(seen['commands']) > 100
    check_commands(seen['commands'])


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_fuzzing_the_joint_commands_keeps_the_world_finite(fuzz_graph, data):
    graph, client, publishers, seen = fuzz_graph
    seen.setdefault('first_joint_state', len(seen['joints']))   # phase A's fuzz before it
    publishers['/joint_commands'].publish(joint_state(data.draw))
    client.spin_once(0.0)


def test_after_the_command_fuzz_the_world_is_finite_and_rejections_counted(fuzz_graph):
    graph, client, publishers, seen = fuzz_graph
    since = drained(client)
    assert wait_for(lambda: healthy(graph, client, since), client, 30.0)
    states = seen['joints'][seen['first_joint_state']:]
    assert len(states) > 100
    for msg in states:
        values = list(msg.position) + list(msg.velocity) + list(msg.effort)
        assert all(math.isfinite(v) for v in values), msg
    assert int(client.diagnostics['/adept_sim'].get('rejected_commands', 0)) > 0
