"""identify against a running graph: through ROS only, interrupted, and with no graph."""

import signal
import subprocess
import sys
import time

import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
import yaml

from adept_common.resources import share_file
from assembly_rigs.graph import (GraphProcess, isolated_domain_id, isolated_env, make_client,
                                 wait_for)

pytestmark = pytest.mark.graph

IDENTIFY = [sys.executable, '-m', 'assembly_rigs.identify']
USER_SPEEDS = [0.5, 0.6, 0.1, 2.0]          # a user's own max_joint_velocity


def call(client, kind, name, request):
    service = client.create_client(kind, name)
    try:
        assert wait_for(service.service_is_ready, client, 30.0), name
        future = service.call_async(request)
        assert wait_for(future.done, client, 30.0), name
        return future.result()
    finally:
        client.destroy_client(service)


def controller_speeds(client) -> list:
    response = call(client, GetParameters, '/nac_controller/get_parameters',
                    GetParameters.Request(names=['max_joint_velocity']))
    return list(response.values[0].double_array_value)


def test_identify_writes_its_file_restores_the_controller_and_stops_quietly(tmp_path):
    domain = isolated_domain_id()
    env = isolated_env(domain)
    output = tmp_path / 'identified.yaml'
    with GraphProcess(domain_id=domain, log_path=str(tmp_path / 'graph.log')):
        client = make_client(domain, lockstep_topics=False)
        try:
            assert wait_for(lambda: client.controller_mode == 'nac', client, 60.0)
            result = call(client, SetParameters, '/nac_controller/set_parameters',
                          SetParameters.Request(parameters=[ParameterMsg(
                              name='max_joint_velocity', value=ParameterValue(
                                  type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                                  double_array_value=USER_SPEEDS))]))
            assert result.results[0].successful
            run = subprocess.run(IDENTIFY + ['inertia', '--joint', '4', '--output',
                                             str(output), '--plots', str(tmp_path / 'plots')],
                                 env=env, capture_output=True, text=True, timeout=240)
            assert run.returncode == 0, run.stderr[-2000:]
            written = yaml.safe_load(output.read_text())
            base = yaml.safe_load(share_file('config/identified.yaml').read_text())
            # Motor 4's inertia measured (the multibody's 0.0083 kg m^2), the rest kept.
            assert written['inertia'][3] == pytest.approx(0.0083, rel=0.10)
            assert written['inertia'][:3] == base['inertia'][:3]
            assert written['coulomb_friction'] == base['coulomb_friction']
            assert (tmp_path / 'identified.json').is_file()
            assert (tmp_path / 'plots' / 'inertia_motor4.png').stat().st_size > 1000
            assert wait_for(lambda: client.controller_mode == 'nac', client, 10.0)
            assert controller_speeds(client) == USER_SPEEDS     # the user's, not defaults

            # Ctrl-C in the middle: a quiet stop, the file untouched, the controller back.
            before = output.read_text()
            process = subprocess.Popen(IDENTIFY + ['friction', '--joint', '1', '--output',
                                                   str(output)], env=env,
                                       stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                       text=True)
            try:
                assert wait_for(lambda: client.controller_mode == 'raw', client, 60.0)
                time.sleep(1.0)
                process.send_signal(signal.SIGINT)
                _, err = process.communicate(timeout=60)
            finally:
                if process.poll() is None:
                    process.kill()
            assert process.returncode == 130, err[-2000:]
            assert 'Traceback' not in err and 'interrupted' in err
            assert output.read_text() == before
            assert wait_for(lambda: client.controller_mode == 'nac', client, 10.0)
            assert controller_speeds(client) == USER_SPEEDS
        finally:
            client.close()


def test_no_graph_stops_with_a_reason_and_leaves_the_file(tmp_path):
    env = isolated_env(isolated_domain_id())
    output = tmp_path / 'identified.yaml'
    output.write_text(share_file('config/identified.yaml').read_text() + '# old\n')
    before = output.read_text()
    run = subprocess.run(IDENTIFY + ['friction', '--output', str(output),
                                     '--ready-timeout', '2'],
                         env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 1
    assert 'the graph is not ready' in run.stderr and '/joint_states' in run.stderr
    assert output.read_text() == before
