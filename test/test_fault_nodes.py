"""Faults in a graph of hand-started nodes (no bringup to stop the others): a dead sensor or
controller ends the running assembly with a reason naming it, the rest of the graph keeps
itself safe, the recorder's bag stays complete, and a restarted controller is taken back.
"""

import json
import os
from pathlib import Path
import signal
import sys

import pytest

from adept_common.resources import share_file
from assembly_records.bag import read_messages
from assembly_rigs.bringup import NODES, RECORDER, ros_args
from assembly_rigs.graph import (complete_bags, GraphProcess, isolated_domain_id, make_client,
                                 start_assembly, subscribed_by, wait_for, wait_result)

pytestmark = pytest.mark.graph

PLUGIN = Path(__file__).resolve().parent / 'plugins' / 'press_release' / 'registration.py'
MS = 1_000_000


class HandStarted:
    """Every node (and the recorder) started by hand, each its own process group."""

    def __init__(self, tmp_path, domain: int, params_text: str) -> None:
        params = tmp_path / 'params.yaml'
        params.write_text(params_text)
        self.files = [str(share_file('config/ft_sensor.yaml')), str(params)]
        self.tmp_path = tmp_path
        self.domain = domain
        self.nodes = {}

    def start(self, name: str) -> None:
        module = dict(NODES + (RECORDER,))[name]
        node = GraphProcess(domain_id=self.domain,
                            command=[sys.executable, '-m', module] + ros_args(name, self.files),
                            log_path=str(self.tmp_path / f'{name}_{len(self.nodes)}.log'))
        node.start()
        self.nodes.setdefault(name, []).append(node)

    def kill(self, name: str, sig=signal.SIGKILL) -> None:
        node = self.nodes[name][-1]
        os.killpg(node.process.pid, sig)
        node.process.wait(timeout=30)

    def stop_all(self) -> None:
        for name in ('assembly_supervisor', 'nac_controller', 'ft_sensor', 'adept_sim',
                     'bag_recorder'):            # the recorder last: it keeps the final result
            for node in self.nodes.get(name, []):
                node.stop()

    def log(self, name: str) -> str:
        return ''.join(p.read_text() for p in sorted(self.tmp_path.glob(f'{name}_*.log')))


def params_for(bags) -> str:
    return f"""adept_sim:
  ros__parameters:
    task: press_release
assembly_supervisor:
  ros__parameters:
    press_release.press_time_s: 3.0
bag_recorder:
  ros__parameters:
    output: {bags}
    discovery_period_s: 0.2
"""


def pressing(graph, names, recorded=()):
    """Start the nodes, then an assembly; return the client once it presses.

    recorded: topics the recorder must have subscribed to before the assembly starts (its
    discovery, like any subscriber's, can lag a publisher by seconds on a loaded machine).
    """
    for name in names:
        graph.start(name)
    client = make_client(graph.domain, lockstep_topics=False)
    try:
        assert wait_for(lambda: client.task is not None, client, 60.0)
        for topic in recorded:
            assert wait_for(lambda: subscribed_by(client, topic, 'bag_recorder'), client,
                            30.0), f'the recorder did not subscribe to {topic}'
        start_assembly(client, '/assembly/start_press_release', 90.0)
        assert wait_for(lambda: client.assembly_state == 'PRESS', client, 60.0)
    except BaseException:
        client.close()
        raise
    return client


def recorded(bag, topic, kind):
    from rclpy.serialization import deserialize_message
    return [deserialize_message(m.data, kind) for m in read_messages(bag, topics=[topic])]


def test_a_killed_sensor_is_named_the_controller_holds_and_the_bag_keeps_the_result(
        tmp_path, monkeypatch):
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    monkeypatch.setenv('FGA_ASSEMBLY_PLUGINS', str(PLUGIN))
    bags = tmp_path / 'bags'
    domain = isolated_domain_id()
    graph = HandStarted(tmp_path, domain, params_for(bags))
    try:
        client = pressing(graph, ('bag_recorder', 'adept_sim', 'ft_sensor', 'nac_controller',
                                  'assembly_supervisor'),
                          recorded=('/ft_sensor/wrench', '/joint_commands', '/assembly/result'))
        try:
            graph.kill('ft_sensor')
            result = wait_result(client, 30.0)
            assert result is not None, graph.log('assembly_supervisor')[-2000:]
            assert result['outcome'] == 'failed'
            assert result['reason'].startswith('no /ft_sensor/wrench (ft_sensor) for 5 s'), \
                result['reason']

            def holding():          # past the 300 ms window checked below, with room
                status = client.diagnostics.get('/nac_controller', {})
                return status.get('safe_hold') == 'True' \
                    and int(status.get('stale_sensor_cycles', 0)) > 400
            assert wait_for(holding, client, 30.0), client.diagnostics.get('/nac_controller')
        finally:
            client.close()
    finally:
        graph.stop_all()
    bag = complete_bags(bags)[0]
    wrench = recorded(bag, '/ft_sensor/wrench', WrenchStamped)
    commands = recorded(bag, '/joint_commands', JointState)
    last_wrench_ns = max(w.header.stamp.sec * 10**9 + w.header.stamp.nanosec for w in wrench)
    stamps = sorted(c.header.stamp.sec * 10**9 + c.header.stamp.nanosec for c in commands)
    # The recorder may miss the sensor's very last wrench (the kill comes right after it):
    # answers up to 2 ms past the last recorded one are the normal ones.
    stale = [s for s in stamps if s > last_wrench_ns + 2 * MS]
    # No wrench for 20 ms of sim time: from then on the controller answers every step in
    # safe hold (the sim does not crawl on lockstep timeouts).
    assert stale and stale[0] <= last_wrench_ns + 23 * MS, (stale[:3], last_wrench_ns)
    window = {s for s in stale if s < stale[0] + 300 * MS}
    # (a lockstep miss on a loaded machine may skip the odd step)
    assert len(window) >= 285, (len(window), len(stale))
    finals = [json.loads(m.data) for m in recorded(bag, '/assembly/result', String)]
    assert finals[-1]['outcome'] == 'failed' and 'ft_sensor' in finals[-1]['reason']


def test_a_killed_controller_stops_the_sim_safely_and_a_restarted_one_is_taken_back(
        tmp_path, monkeypatch):
    monkeypatch.setenv('FGA_ASSEMBLY_PLUGINS', str(PLUGIN))
    domain = isolated_domain_id()
    graph = HandStarted(tmp_path, domain, params_for(tmp_path / 'bags'))
    try:
        client = pressing(graph, ('adept_sim', 'ft_sensor', 'nac_controller',
                                  'assembly_supervisor'))
        try:
            graph.kill('nac_controller')
            result = wait_result(client, 30.0)
            assert result is not None and result['outcome'] == 'failed'
            assert result['reason'].startswith('nac_controller stopped'), result['reason']
            assert wait_for(lambda: client.diagnostics.get('/adept_sim', {}).get(
                'safe_stop') == 'True', client, 30.0), client.diagnostics.get('/adept_sim')
            refused = client.call('/assembly/start_press_release')
            assert not refused.success and 'nac_controller' in refused.message
            graph.start('nac_controller')
            client.result = None
            start_assembly(client, '/assembly/start_press_release', 90.0)
            again = wait_result(client, 60.0)
            assert again is not None and again['outcome'] == 'assembled', again
            assert client.diagnostics.get('/adept_sim', {}).get('safe_stop') == 'False'
        finally:
            client.close()
    finally:
        graph.stop_all()
