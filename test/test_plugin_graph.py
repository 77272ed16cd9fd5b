"""An assembly registered from the test directory alone runs through the graph by its service.

The toy plug-in (test/plugins/press_release: descend, press, retract) reaches every process
through FGA_ASSEMBLY_PLUGINS; no file of the package names it. Its parameters ask for IFC
and a compliant RCC: the supervisor sets both before the run and records them.
"""

from pathlib import Path

import pytest

from assembly_rigs.graph import (GraphProcess, isolated_domain_id, make_client,
                                 start_assembly, wait_for, wait_result)

pytestmark = pytest.mark.graph

PLUGIN = Path(__file__).resolve().parent / 'plugins' / 'press_release' / 'registration.py'


def test_a_plugin_assembly_runs_through_the_graph_by_its_service(tmp_path, monkeypatch):
    monkeypatch.setenv('FGA_ASSEMBLY_PLUGINS', str(PLUGIN))
    params = tmp_path / 'press.yaml'
    params.write_text("""adept_sim:
  ros__parameters:
    task: press_release
    press_release.depth_m: 0.008
assembly_supervisor:
  ros__parameters:
    press_release.press_force_n: 20.0
    press_release.controller: ifc
    press_release.rcc: compliant
""")
    domain = isolated_domain_id()
    with GraphProcess(domain_id=domain, args=['--params-file', str(params)],
                      log_path=str(tmp_path / 'graph.log')):
        client = make_client(domain, lockstep_topics=False)
        try:
            assert wait_for(lambda: client.task is not None, client, 60.0)
            assert client.task['name'] == 'press_release'
            assert client.task['top_z'] == pytest.approx(0.21 - 0.008)
            message = start_assembly(client, '/assembly/start_press_release', 90.0)
            assert message.startswith('press_release started: seed 0, plate top at 0.202 m')
            assert 'controller ifc, RCC compliant' in message
            result = wait_result(client, 60.0)
            assert result is not None, 'no result'
            assert wait_for(lambda: client.controller_mode == 'ifc', client, 10.0)
            assert wait_for(lambda: client.diagnostics.get('/adept_sim', {}).get(
                'rcc_locked') == 'False', client, 10.0)
        finally:
            client.close()
    assert result['task'] == 'press_release' and result['outcome'] == 'assembled', result
    assert result['controller'] == 'ifc' and result['rcc'] == 'compliant'
    assert list(result['figures']['time_per_state_s']) == ['DESCEND', 'PRESS', 'RELEASE']
    # IFC does not mask the nut's friction (12 N Coulomb, thesis 3.2): the 20 N press
    # arrives as about 8 N (NAC presses 20 N; test_trial.py).
    assert result['figures']['press_force_mean_n'] == pytest.approx(20.0 - 12.0, abs=4.0)
