"""The part driven into a wall through the real graph: the break-away device or the force
limit ends the assembly with the reason, nothing non-finite appears on any recorded topic,
and after a trip the graph refuses starts until /adept_sim/reset re-attaches the stack."""

import json
import math
from pathlib import Path

import pytest

from assembly_records.bag import read_messages
from assembly_rigs.graph import (complete_bags, GraphProcess, isolated_domain_id, make_client,
                                 start_assembly, wait_for, wait_recorder, wait_result)

pytestmark = pytest.mark.graph

PLUGIN = Path(__file__).resolve().parent / 'plugins' / 'wall_ram' / 'registration.py'
NUMERIC_TOPICS = {'/joint_states': 'sensor_msgs/msg/JointState',
                  '/joint_commands': 'sensor_msgs/msg/JointState',
                  '/ft_sensor/wrench': 'geometry_msgs/msg/WrenchStamped',
                  '/nac/state': 'sensor_msgs/msg/JointState'}


def numbers(message):
    """Every float of a ROS message, recursively."""
    for name in message.get_fields_and_field_types():
        value = getattr(message, name)
        if isinstance(value, float):
            yield value
        elif hasattr(value, 'get_fields_and_field_types'):
            yield from numbers(value)
        elif hasattr(value, '__len__') and not isinstance(value, str):
            for item in value:
                if isinstance(item, float):
                    yield item
                elif hasattr(item, 'get_fields_and_field_types'):
                    yield from numbers(item)


@pytest.mark.parametrize('guard, sim, supervisor, reason', [
    ('break-away', 'breakaway_tangential_force_n: 120.0', '',
     'the break-away device tripped (tangential force'),
    ('force limit', 'breakaway_tangential_force_n: 0.0\n    breakaway_bending_moment_nm: 0.0',
     'wall_ram.max_force_n: 50.0',
     'force limit: force'),
])
def test_a_part_rammed_into_a_wall_trips_a_guard(tmp_path, monkeypatch, guard, sim,
                                                 supervisor, reason):
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    types = {'JointState': JointState, 'WrenchStamped': WrenchStamped}
    monkeypatch.setenv('FGA_ASSEMBLY_PLUGINS', str(PLUGIN))
    bags = tmp_path / 'bags'
    params = tmp_path / 'ram.yaml'
    params.write_text(f"""adept_sim:
  ros__parameters:
    task: wall_ram
    {sim}
assembly_supervisor:
  ros__parameters:
    {supervisor or 'wall_ram.speed_m_s: 0.2'}
bag_recorder:
  ros__parameters:
    output: {bags}
    discovery_period_s: 0.2
""")
    domain = isolated_domain_id()
    with GraphProcess(domain_id=domain, args=['--record', '--params-file', str(params)],
                      log_path=str(tmp_path / 'graph.log')):
        client = make_client(domain, lockstep_topics=False)
        try:
            assert wait_for(lambda: client.task is not None, client, 60.0)
            # Every stream recorded for a while first (the recorder discovers topics every
            # 0.2 s, and one node's publishers can match it seconds after another's): a ram
            # started at once trips within 0.5 s of sim time, a short bag.

            def step():
                return int(client.diagnostics.get('/adept_sim', {}).get('step', 0))
            wait_recorder(client, 30.0, topics=tuple(NUMERIC_TOPICS))
            before = step()                 # reported up to 1 s before: wait for a later one
            assert wait_for(lambda: step() != before, client, 30.0)
            recorded_from = step()
            assert wait_for(lambda: step() > recorded_from + 600, client, 60.0)
            start_assembly(client, '/assembly/start_wall_ram', 90.0)
            result = wait_result(client, 60.0)
            assert result is not None, (tmp_path / 'graph.log').read_text()[-2000:]
            assert result['outcome'] == 'failed' and result['reason'].startswith(reason), result
            if guard == 'break-away':
                refused = client.call('/assembly/start_wall_ram')
                assert not refused.success
                assert 'break-away device has tripped' in refused.message
                assert client.call('/adept_sim/reset').success
                assert wait_for(lambda: client.diagnostics.get('/adept_sim', {}).get(
                    'breakaway_tripped') == 'False', client, 30.0)
                started = start_assembly(client, '/assembly/start_wall_ram', 30.0)
                assert started.startswith('wall_ram started')
                assert client.call('/assembly/abort').success
            else:
                assert 'backed off 5 mm' in result['reason']
        finally:
            client.close()
    bag = complete_bags(bags)[0]            # finished when the graph stopped
    seen = dict.fromkeys(NUMERIC_TOPICS, 0)
    for message in read_messages(bag, topics=list(NUMERIC_TOPICS)):
        msg = deserialize_message(message.data,
                                  types[NUMERIC_TOPICS[message.topic].split('/')[-1]])
        values = list(numbers(msg))
        assert all(math.isfinite(v) for v in values), (message.topic, values)
        seen[message.topic] += 1
    assert all(count > 500 for count in seen.values()), seen
    results = [json.loads(deserialize_message(m.data, String).data)
               for m in read_messages(bag, topics=['/assembly/result'])]
    assert any(r.get('outcome') == 'failed' and r['reason'].startswith(reason)
               for r in results), results
    if guard == 'break-away':
        states = [json.loads(deserialize_message(m.data,
                                                 String).data)
                  for m in read_messages(bag, topics=['/adept_sim/breakaway'])]
        assert any(s['tripped'] for s in states), states
