"""End-to-end peg-in-hole: the whole graph as real processes, the supervisor's services.

The run is recorded (bag_recorder, one file per assembly) and the bag is then read back:
info, plots, a render, and the supervisor's automaton re-driven from it.
"""

import json

import pytest

from adept_nac.resources import share_file
from assembly_supervisor import bag_cli
from assembly_supervisor.bag import bag_info
from assembly_supervisor.graph import (GraphProcess, isolated_domain_id, make_client,
                                       start_assembly, wait_bags, wait_for, wait_result)

SEED = 3


@pytest.fixture
def graph(tmp_path):
    params = tmp_path / 'two_layers.yaml'
    params.write_text(f"""adept_sim:
  ros__parameters:
    task_seed: {SEED}
    task_layers: 2
bag_recorder:
  ros__parameters:
    output: {tmp_path / 'bags'}
    per_assembly: true
""")
    domain = isolated_domain_id()
    with GraphProcess(domain_id=domain, log_path=str(tmp_path / 'graph.log'), args=[
            '--record', '--params-file', str(share_file('config/peg_in_hole.yaml')),
            '--params-file', str(params)]):
        client = make_client(domain, lockstep_topics=False)
        try:
            yield client
        finally:
            client.close()


def test_two_layer_peg_in_hole_assembles_through_the_graph(graph, tmp_path):
    client = graph
    message = start_assembly(client, '/assembly/start_peg_in_hole', 120.0)
    assert f'seed {SEED}, 2 layers, strategy thesis' in message
    again = client.call('/assembly/start_peg_in_hole')
    assert not again.success and 'an assembly is running' in again.message
    result = wait_result(client, 300.0)
    assert result is not None, 'no result'
    assert result['outcome'] == 'assembled', result
    assert result['success'] and result['task'] == 'peg_in_hole' and result['seed'] == SEED
    assert result['controller'] == 'nac' and result['strategy'] == 'thesis'
    figures = result['figures']
    assert set(figures['search_time_per_layer_s']) == {'1', '2'}
    assert figures['boundary_location_s'] > 0.0
    assert 0.0 < result['total_time_s'] < 120.0
    # Every transition was published, in order, ending in ACCEPT.
    wait_for(lambda: client.events and client.events[-1]['to'] == 'ACCEPT', client, 5.0)
    events = client.events
    assert events[0]['event'] == 'start' and events[-1]['to'] == 'ACCEPT'
    assert all(a['to'] == b['from'] for a, b in zip(events, events[1:]))
    tops = [e['to'].split('/')[0] for e in events]
    for state in ('M1', 'S1', 'M2', 'S2', 'M3'):
        assert state in tops
    assert client.assembly_state == 'ACCEPT'
    # After a reset of the simulator (fixture rebuilt), a new run can be aborted.
    assert client.call('/adept_sim/reset').success
    assert wait_for(lambda: client.assembly_state == 'IDLE', client, 30.0)   # seen the reset
    start_assembly(client, '/assembly/start_peg_in_hole', 60.0)
    wait_for(lambda: client.assembly_state not in (None, 'ACCEPT'), client, 30.0)
    aborted = client.call('/assembly/abort')
    assert aborted.success
    result = wait_result(client, 30.0)
    wait_for(lambda: client.result['outcome'] == 'aborted', client, 10.0)
    assert client.result['outcome'] == 'aborted' and not client.result['success']
    assert 'aborted on request' in client.result['reason']
    assert not client.call('/assembly/abort').success
    # One bag per assembly, named after task and seed, closed with the result as metadata.
    bags = wait_bags(tmp_path / 'bags', 2, client, 60.0)
    assert len(bags) == 2
    assert all(b.name.startswith(f'peg_in_hole_seed{SEED}_') for b in bags)
    outcomes = {bag_info(b)['metadata']['assembly_result']['outcome']: b for b in bags}
    assert set(outcomes) == {'assembled', 'aborted'}
    assembled = outcomes['assembled']
    info = bag_info(assembled)
    assert json.loads(info['metadata']['assembly_result']['figures'])['search_time_per_layer_s']
    for topic in ('/joint_states', '/ft_sensor/wrench', '/assembly/events', '/scene/markers',
                  '/scene/task', '/assembly/result', '/nac/attractor'):
        assert info['topics'][topic]['count'] > 0, topic
    # Re-driving the automaton from the recorded sensed data gives the recorded states.
    report = bag_cli.redrive(bag_cli.load_run(assembled))
    assert report['match'], report
    assert report['outcome'] == 'assembled' and len(report['recorded']) > 5
    # A strategy change shows up as a different sequence.
    changed = bag_cli.redrive(bag_cli.load_run(assembled), {'strategy': 'improved'})
    assert not changed['match']
    plots = tmp_path / 'plots'
    with pytest.raises(SystemExit) as done:
        bag_cli.main(['plot', str(assembled), '--out', str(plots),
                      '--series', '/nac/state:position[2]'])
    assert done.value.code == 0
    assert len(list(plots.glob('*.png'))) == 3
    gif = tmp_path / 'run.gif'
    with pytest.raises(SystemExit) as done:
        bag_cli.main(['render', str(assembled), '--out', str(gif), '--max-frames', '4',
                      '--width', '64', '--height', '48'])
    assert done.value.code == 0 and gif.stat().st_size > 1000
