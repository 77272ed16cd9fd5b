"""End-to-end peg-in-hole: the whole graph as real processes, the supervisor's services.

One module-scoped run (a two-layer assembly, recorded per assembly) serves the tests that
read its result, events and bag; each of those can run alone. Reset and abort have a graph
of their own.
"""

import json

import pytest

from adept_common.resources import share_file
from assembly_records import bag_cli
from assembly_records.bag import bag_info
from assembly_rigs.graph import (GraphProcess, isolated_domain_id, make_client,
                                 start_assembly, wait_bags, wait_for, wait_recorder,
                                 wait_result)

pytestmark = pytest.mark.graph

SEED = 8


def two_layer_graph(tmp_path, *, record: bool):
    params = tmp_path / 'two_layers.yaml'
    params.write_text(f"""/**:
  ros__parameters:
    seed: {SEED}
adept_sim:
  ros__parameters:
    peg_in_hole.layers: 2
bag_recorder:
  ros__parameters:
    output: {tmp_path / 'bags'}
    per_assembly: true
    # The controller's 1 kHz diagnostic streams are published only while subscribed: left
    # out here, the graph ran 15% faster (test_recording_graph records /nac/state).
    exclude: ['/nac/state', '/nac/virtual_wrench']
""")
    args = ['--params-file', str(share_file('config/peg_in_hole.yaml')),
            '--params-file', str(params)] + (['--record'] if record else [])
    domain = isolated_domain_id()
    return domain, GraphProcess(domain_id=domain, log_path=str(tmp_path / 'graph.log'),
                                args=args)


@pytest.fixture(scope='module')
def assembled(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp('assembly')
    domain, graph = two_layer_graph(tmp_path, record=True)
    with graph:
        client = make_client(domain, lockstep_topics=False)
        try:
            wait_recorder(client, 60.0)
            message = start_assembly(client, '/assembly/start_peg_in_hole', 120.0)
            again = client.call('/assembly/start_peg_in_hole')
            result = wait_result(client, 300.0)
            assert result is not None, 'no result'
            wait_for(lambda: client.events and client.events[-1]['to'] == result[
                'final_state'], client, 5.0)
            bags = wait_bags(tmp_path / 'bags', 1, client, 60.0)
            yield {'message': message, 'again': again, 'result': result,
                   'events': list(client.events), 'state': client.assembly_state,
                   'bags': bags, 'tmp': tmp_path}
        finally:
            client.close()


def test_a_two_layer_peg_in_hole_assembles_through_the_graph(assembled):
    assert f'seed {SEED}, 2 layers, strategy thesis' in assembled['message']
    result = assembled['result']
    assert result['outcome'] == 'assembled', result
    assert result['success'] and result['task'] == 'peg_in_hole' and result['seed'] == SEED
    assert result['controller'] == 'nac' and result['strategy'] == 'thesis'
    assert result['rcc'] == 'locked'
    figures = result['figures']
    assert set(figures['search_time_per_layer_s']) == {'1', '2'}
    assert figures['boundary_location_s'] > 0.0
    assert 0.0 < result['total_time_s'] < 120.0
    assert assembled['state'] == 'ACCEPT'


def test_a_second_start_while_running_is_refused(assembled):
    again = assembled['again']
    assert not again.success and 'an assembly is running (peg_in_hole)' in again.message


def test_every_transition_is_published_in_order(assembled):
    events = assembled['events']
    assert events[0]['event'] == 'start' and events[-1]['to'] == 'ACCEPT'
    assert all(a['to'] == b['from'] for a, b in zip(events, events[1:]))
    tops = [e['to'].split('/')[0] for e in events]
    for state in ('M1', 'S1', 'M2', 'S2', 'M3'):
        assert state in tops


def test_the_bag_holds_the_run_and_closes_with_its_result(assembled):
    bags = assembled['bags']
    assert len(bags) == 1 and bags[0].name.startswith(f'peg_in_hole_seed{SEED}_')
    info = bag_info(bags[0])
    metadata = info['metadata']['assembly_result']
    assert metadata['outcome'] == 'assembled'
    assert json.loads(metadata['figures'])['search_time_per_layer_s']
    for topic in ('/joint_states', '/ft_sensor/wrench', '/assembly/events', '/scene/markers',
                  '/scene/task', '/assembly/result', '/nac/attractor', '/nac/mode'):
        assert info['topics'][topic]['count'] > 0, topic
    assert '/nac/state' not in info['topics']          # the recorder's exclude


def test_the_bag_redrives_to_the_recorded_states(assembled):
    report = bag_cli.redrive(bag_cli.load_run(assembled['bags'][0]))
    assert report['match'], report
    assert report['outcome'] == 'assembled' and len(report['recorded']) > 5


def test_a_strategy_change_shows_in_the_redrive(assembled):
    changed = bag_cli.redrive(bag_cli.load_run(assembled['bags'][0]), {'strategy': 'improved'})
    assert not changed['match']


def test_the_bag_plots_and_renders(assembled, tmp_path):
    bag = assembled['bags'][0]
    plots = tmp_path / 'plots'
    with pytest.raises(SystemExit) as done:
        bag_cli.main(['plot', str(bag), '--out', str(plots),
                      '--series', '/joint_states:velocity[2]'])
    assert done.value.code == 0
    assert len(list(plots.glob('*.png'))) == 3
    gif = tmp_path / 'run.gif'
    with pytest.raises(SystemExit) as done:
        bag_cli.main(['render', str(bag), '--out', str(gif), '--max-frames', '4',
                      '--width', '64', '--height', '48'])
    assert done.value.code == 0 and gif.stat().st_size > 1000


def test_after_a_reset_a_new_run_can_be_aborted(tmp_path):
    domain, graph = two_layer_graph(tmp_path, record=False)
    with graph:
        client = make_client(domain, lockstep_topics=False)
        try:
            assert not client.call('/assembly/abort').success        # nothing runs
            start_assembly(client, '/assembly/start_peg_in_hole', 120.0)
            assert wait_for(lambda: client.assembly_state not in (None, 'IDLE',
                                                                  'CONFIGURING'),
                            client, 30.0)
            assert client.call('/adept_sim/reset').success
            # The reset ends the run and the supervisor goes idle.
            assert wait_for(lambda: client.assembly_state == 'IDLE'
                            and client.result.get('outcome') == 'failed', client, 30.0)
            assert 'adept_sim reset' in client.result['reason']
            start_assembly(client, '/assembly/start_peg_in_hole', 60.0)
            assert wait_for(lambda: client.assembly_state not in ('IDLE', 'CONFIGURING'),
                            client, 30.0)
            aborted = client.call('/assembly/abort')
            assert aborted.success
            assert wait_for(lambda: client.result.get('outcome') == 'aborted', client, 10.0)
            assert not client.result['success']
            assert 'aborted on request' in client.result['reason']
            assert not client.call('/assembly/abort').success
        finally:
            client.close()
