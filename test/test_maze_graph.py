"""The peg-in-maze through the real graph: a configuration without detours, by its service.

adept_sim builds the configuration and the hole offsets from its `peg_in_maze.*` parameters
and publishes them on /scene/task; the supervisor is started by /assembly/start_peg_in_maze
and reaches the floor through all six layers with the key along +x: no turn, no backtrack.
The holes step 3 mm from layer to layer (the seed's layers where they rest), so each search
is short (the drawn holes of seed 1 made it a 60-150 s sim-time run; the offline bench
covers those). A probe's false "key blocked" may make it identify a layer on the way (the
start's sim time, so the noise, differs between runs); any layer it identifies must be
identified right.
"""

import numpy as np
import pytest

from adept_sim.fixtures.layers import CONTAINER_CENTRE_M, rotation
from adept_sim.fixtures.peg_in_maze import maze_task
from assembly_rigs.graph import (GraphProcess, isolated_domain_id, make_client,
                                 start_assembly, wait_for, wait_result)

CONFIGURATION = 'C,SS+,SS+,DS,C,C'
SEED = 1
STEP_M = 0.003


def stepped_offsets(seed: int, configuration: str, step_m: float) -> list:
    """Return hole offsets (x, y per layer) that put hole i step_m * i along +y of hole 0.

    In the world, with each layer where the seed rests it (given offsets do not change the
    layers' draw).
    """
    layout = maze_task(seed, configuration, [0.0] * 12).layout
    centre = np.array(CONTAINER_CENTRE_M)
    offsets = []
    for i, (shift, yaw) in enumerate(zip(layout.layer_shifts, layout.layer_yaws)):
        target = centre + np.array([-0.020, -0.015 + step_m * i])
        offsets += [float(v) for v in rotation(-yaw) @ (target - centre - np.array(shift))]
    return offsets


@pytest.mark.unit
def test_stepped_offsets_put_the_holes_in_a_line():
    offsets = stepped_offsets(SEED, CONFIGURATION, STEP_M)
    layout = maze_task(SEED, CONFIGURATION, offsets).layout
    holes = np.array([layout.hole_position(i) for i in range(1, 7)])
    assert np.allclose(np.diff(holes, axis=0), [0.0, STEP_M], atol=1e-9)


@pytest.mark.graph
def test_a_maze_without_detours_assembles_through_the_graph(tmp_path):
    params = tmp_path / 'maze.yaml'
    params.write_text(f"""adept_sim:
  ros__parameters:
    task: peg_in_maze
    seed: {SEED}
    peg_in_maze.configuration: '{CONFIGURATION}'
    peg_in_maze.hole_offsets: {stepped_offsets(SEED, CONFIGURATION, STEP_M)}
""")
    domain = isolated_domain_id()
    with GraphProcess(domain_id=domain, args=['--params-file', str(params)],
                      log_path=str(tmp_path / 'graph.log')):
        client = make_client(domain, lockstep_topics=False)
        try:
            assert wait_for(lambda: client.task is not None, client, 60.0)
            assert client.task['name'] == 'peg_in_maze'
            assert client.task['configuration'] == CONFIGURATION
            holes = np.array([client.task['hole_offsets']]).reshape(-1)
            assert np.allclose(holes, stepped_offsets(SEED, CONFIGURATION, STEP_M))
            message = start_assembly(client, '/assembly/start_peg_in_maze', 90.0)
            assert message.startswith(f'peg_in_maze started: seed {SEED}'), message
            # A hang guard, not a speed target: ~11 s of sim time, at 100-500 steps/s.
            result = wait_result(client, 240.0)
            if result is None:        # where the automaton got to, in full in the report
                print('state:', client.assembly_state)
                for event in client.events:
                    print(event.get('time'), event.get('event'), event.get('to'),
                          event.get('values'))
                print((tmp_path / 'graph.log').read_text()[-3000:])
            assert result is not None, f'no result in time; state {client.assembly_state}'
        finally:
            client.close()
    assert result['outcome'] == 'assembled', result
    figures = result['figures']
    assert figures['depth_reached'] == 6
    assert figures['turns'] == 0 and figures['backtracks'] == 0
    kinds = [layer.rstrip('+-') for layer in CONFIGURATION.split(',')]
    for identified in figures['identifications']:
        assert identified['type'] == kinds[identified['layer'] - 1], identified
