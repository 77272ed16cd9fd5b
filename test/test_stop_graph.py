"""Stopping the graph: Ctrl-C in a terminal and SIGTERM stop every node quietly.

Ctrl-C in a terminal sends SIGINT to the whole process group (bringup and every node at once),
then bringup stops the others again; SIGTERM goes to bringup alone. Either way: exit status 0
(README "bringup"), and no node prints a traceback, a FATAL log or an abort.
"""

import os
import signal
import subprocess

import pytest

from assembly_rigs.graph import GraphProcess, isolated_domain_id, make_client, wait_for

pytestmark = pytest.mark.graph

NOISE = ('Traceback', '[FATAL]', 'terminate called', 'Fatal Python error',
         'error_already_set', 'KeyboardInterrupt', 'context is invalid')


@pytest.mark.parametrize('how', ['ctrl_c_to_the_group', 'sigterm_to_bringup'])
def test_the_graph_stops_quietly(tmp_path, how):
    log = tmp_path / 'graph.log'
    domain = isolated_domain_id()
    graph = GraphProcess(domain_id=domain, log_path=str(log))
    graph.start()
    try:
        client = make_client(domain, lockstep_topics=False)
        try:
            def step():
                return int(client.diagnostics.get('/adept_sim', {}).get('step', 0))
            assert wait_for(lambda: step() > 1000, client, 90.0), 'the graph did not run'
        finally:
            client.close()
        if how == 'ctrl_c_to_the_group':
            os.killpg(graph.process.pid, signal.SIGINT)
        else:
            graph.process.send_signal(signal.SIGTERM)
        code = graph.process.wait(timeout=30)
    except subprocess.TimeoutExpired:
        code = None
    finally:
        graph.stop()
    text = log.read_text()
    assert code == 0, text[-3000:]
    found = [line for line in text.splitlines() if any(n in line for n in NOISE)]
    assert not found, '\n'.join(found[:20])
