"""The peg-in-maze through the real graph: a configuration without detours, by its service.

adept_sim builds the configuration from its `peg_in_maze.configuration` parameter and
publishes it on /scene/task; the supervisor is started by /assembly/start_peg_in_maze and
reaches the floor through all six layers with the key along +x: no turn, no backtrack.
A probe's false "key blocked" may make it identify a layer on the way (the start's sim time,
so the noise, differs between runs); any layer it identifies must be identified right.
"""

import pytest

from assembly_rigs.graph import (GraphProcess, isolated_domain_id, make_client,
                                 start_assembly, wait_for, wait_result)

pytestmark = pytest.mark.graph

CONFIGURATION = 'C,SS+,SS+,DS,C,C'


def test_a_maze_without_detours_assembles_through_the_graph(tmp_path):
    params = tmp_path / 'maze.yaml'
    params.write_text(f"""adept_sim:
  ros__parameters:
    task: peg_in_maze
    seed: 1
    peg_in_maze.configuration: '{CONFIGURATION}'
""")
    domain = isolated_domain_id()
    with GraphProcess(domain_id=domain, args=['--params-file', str(params)],
                      log_path=str(tmp_path / 'graph.log')):
        client = make_client(domain, lockstep_topics=False)
        try:
            assert wait_for(lambda: client.task is not None, client, 60.0)
            assert client.task['name'] == 'peg_in_maze'
            assert client.task['configuration'] == CONFIGURATION
            message = start_assembly(client, '/assembly/start_peg_in_maze', 90.0)
            assert message.startswith('peg_in_maze started: seed 1'), message
            result = wait_result(client, 240.0)
            # On a timeout: where the automaton got to (its state and last transitions).
            events = [(e.get('time'), e.get('event'), e.get('to')) for e in client.events[-15:]]
            assert result is not None, (client.assembly_state, events,
                                        (tmp_path / 'graph.log').read_text()[-2000:])
        finally:
            client.close()
    assert result['outcome'] == 'assembled', result
    figures = result['figures']
    assert figures['depth_reached'] == 6
    assert figures['turns'] == 0 and figures['backtracks'] == 0
    kinds = [layer.rstrip('+-') for layer in CONFIGURATION.split(',')]
    for identified in figures['identifications']:
        assert identified['type'] == kinds[identified['layer'] - 1], identified
