"""Faults in a running graph: a node that dies mid-assembly ends it with a final result.

When a child of bringup dies, bringup writes why to its stop-reason file, stops the supervisor
first (which ends the running assembly as `failed`, naming the node and its exit code, and
publishes that result), then the others, the recorder last: the bag holds the final result.
"""

import json
import os
from pathlib import Path
import signal
import subprocess

import pytest

from assembly_records.bag import read_messages
from assembly_rigs.graph import (GraphProcess, isolated_domain_id, make_client,
                                 start_assembly, wait_for, wait_recorder)

pytestmark = pytest.mark.graph

PLUGIN = Path(__file__).resolve().parent / 'plugins' / 'press_release' / 'registration.py'


def test_a_node_killed_mid_assembly_ends_it_with_a_recorded_final_result(tmp_path,
                                                                         monkeypatch):
    monkeypatch.setenv('FGA_ASSEMBLY_PLUGINS', str(PLUGIN))
    bags = tmp_path / 'bags'
    params = tmp_path / 'press.yaml'
    params.write_text(f"""adept_sim:
  ros__parameters:
    task: press_release
assembly_supervisor:
  ros__parameters:
    press_release.press_time_s: 10.0
bag_recorder:
  ros__parameters:
    output: {bags}
    discovery_period_s: 0.2
""")
    domain = isolated_domain_id()
    graph = GraphProcess(domain_id=domain, args=['--record', '--params-file', str(params)],
                         log_path=str(tmp_path / 'graph.log'))
    graph.start()
    try:
        client = make_client(domain, lockstep_topics=False)
        try:
            assert wait_for(lambda: client.task is not None, client, 60.0)
            wait_recorder(client, 30.0, graph)   # the recorder is part of what is tested
            start_assembly(client, '/assembly/start_press_release', 90.0)
            assert wait_for(lambda: client.assembly_state == 'PRESS', client, 60.0), \
                client.assembly_state
        finally:
            client.close()
        sensor = subprocess.run(['pgrep', '-P', str(graph.process.pid), '-f',
                                 'adept_sim.ft_sensor_node'], capture_output=True, text=True)
        os.kill(int(sensor.stdout.split()[0]), signal.SIGKILL)
        code = graph.process.wait(timeout=60)
    finally:
        graph.stop()
    log = (tmp_path / 'graph.log').read_text()
    assert code == 1 and 'bringup: ft_sensor exited with code -9' in log, log[-2000:]
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String
    results = [json.loads(deserialize_message(m.data, String).data)
               for path in sorted(bags.rglob('*.mcap'))
               for m in read_messages(path, topics=['/assembly/result'])]
    final = [r for r in results if r.get('outcome') is not None]
    assert final, (results, log[-2000:])
    assert final[-1]['outcome'] == 'failed'
    assert final[-1]['reason'] == 'ft_sensor exited with code -9'
