"""Every service of the graph called in a wrong state: refused with a reason, nothing changes."""

from pathlib import Path

import pytest
from std_srvs.srv import SetBool

from assembly_rigs.graph import (GraphProcess, isolated_domain_id, make_client, start_assembly,
                                 wait_for, wait_result)

pytestmark = pytest.mark.graph

PLUGIN = Path(__file__).resolve().parent / 'plugins' / 'press_release' / 'registration.py'


def refused(client, name, request=None, expected=''):
    response = client.call(name, request)
    assert not response.success, (name, response.message)
    assert expected in response.message, (name, response.message)
    return response.message


def test_every_service_refuses_the_wrong_state_with_a_reason(tmp_path, monkeypatch):
    monkeypatch.setenv('FGA_ASSEMBLY_PLUGINS', str(PLUGIN))
    params = tmp_path / 'press.yaml'
    params.write_text(f"""adept_sim:
  ros__parameters:
    task: press_release
assembly_supervisor:
  ros__parameters:
    press_release.press_time_s: 4.0
bag_recorder:
  ros__parameters:
    output: {tmp_path / 'bags'}
    autostart: false
""")
    domain = isolated_domain_id()
    with GraphProcess(domain_id=domain, args=['--record', '--params-file', str(params)],
                      log_path=str(tmp_path / 'graph.log')):
        client = make_client(domain, lockstep_topics=False)
        try:
            # The supervisor's own view of the fixture (its diagnostics), not only the
            # client's: both read the latched /scene/task, each when discovery matches it.
            def supervisor_sees_the_fixture():
                status = client.diagnostics.get('/assembly_supervisor', {})
                return status.get('fixture') == 'press_release'
            assert wait_for(supervisor_sees_the_fixture, client, 60.0), client.diagnostics
            # Idle: nothing to abort, another task's start, the gripper already closed, the
            # recorder not recording.
            refused(client, '/assembly/abort', expected='no assembly is running')
            refused(client, '/assembly/start_peg_in_hole',
                    expected='adept_sim reports a press_release fixture, not peg_in_hole')
            refused(client, '/adept_sim/gripper', SetBool.Request(data=True),
                    expected='already holds the part')
            refused(client, '/bag_recorder/stop', expected='not recording')
            refused(client, '/bag_recorder/pause', expected='not recording')
            refused(client, '/bag_recorder/resume', expected='not paused')
            assert client.call('/bag_recorder/start').success
            refused(client, '/bag_recorder/start', expected='already recording')
            assert client.call('/bag_recorder/pause').success
            refused(client, '/bag_recorder/pause', expected='paused')
            assert client.call('/bag_recorder/resume').success
            # Running: a second start, a tare under the press; the run goes on untouched.
            start_assembly(client, '/assembly/start_press_release', 90.0)
            assert wait_for(lambda: client.assembly_state == 'PRESS', client, 60.0)
            refused(client, '/assembly/start_press_release',
                    expected='an assembly is running (press_release)')
            refused(client, '/ft_sensor/tare', expected='loaded')
            assert client.assembly_state == 'PRESS'
            result = wait_result(client, 60.0)
            assert result['outcome'] == 'assembled', result
            assert client.call('/bag_recorder/stop').success
        finally:
            client.close()
