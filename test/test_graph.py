"""End-to-end: the graph as real processes in an isolated domain."""

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from adept_common.resources import share_file
from assembly_rigs import cartesian_targets
from assembly_rigs.graph import (GraphProcess, isolated_domain_id, make_client,
                                 pose_errors, wait_for)

pytestmark = pytest.mark.graph

TIMEOUT_S = 60.0
# The slow move of the determinism test lasts beyond this. The outside reader joins whenever
# discovery completes (3.2 s of sim time into a run on a loaded CI machine): 8 s leaves both
# runs several seconds in common.
END_NS = 8_000_000_000


@pytest.fixture
def client_for():
    clients = []

    def factory(domain, **kwargs):
        client = make_client(domain)
        client.record = kwargs.get('record', False)
        clients.append(client)
        return client

    yield factory
    for client in clients:
        client.close()


def test_the_robot_reaches_three_cartesian_targets():
    rows = cartesian_targets.run(timeout_s=TIMEOUT_S, bringup_args=[
        '--params-file', str(share_file('config/joint_control.yaml'))])
    for row in rows:
        assert row['ok'], row
        assert row['position_error_mm'] < 1.0 and row['yaw_error_deg'] < 0.5


def record_run(tmp_path, seed, args=()):
    params = tmp_path / f'seed{seed}.yaml'
    params.write_text(f"""/**:
  ros__parameters:
    seed: {seed}
adept_sim:
  ros__parameters:
    lockstep_timeout_s: 2.0
nac_controller:
  ros__parameters:
    mode: pd
    initial_target: [0.10, 0.55, 0.22, 0.5]
    max_joint_velocity: [0.1, 0.1, 0.01, 0.1]
""")
    domain = isolated_domain_id()
    with GraphProcess(domain_id=domain, args=['--params-file', str(params), *args]):
        client = make_client(domain)      # one rclpy context per domain: closed below
        client.record = True
        try:
            assert wait_for(lambda: client.stamp_ns is not None and client.stamp_ns > 1.0e9,
                            client, TIMEOUT_S)
            time.sleep(0.3)     # the reader stalls while the graph steps: it must catch up
            assert wait_for(lambda: client.stamp_ns > END_NS, client, TIMEOUT_S)
            # a miss (no command in time) changes the run: determinism needs none
            assert wait_for(lambda: '/adept_sim' in client.diagnostics, client, TIMEOUT_S)
            assert client.diagnostics['/adept_sim']['misses'] == '0'
        finally:
            client.close()
    return client.trajectory


def test_the_same_seed_gives_identical_joint_trajectories(tmp_path):
    # Separate processes, then one process whose lockstep topics ride the intra-process bus:
    # the bus changes the transport, not the run, and this outside reader gets every step.
    first = record_run(tmp_path, seed=5)
    second = record_run(tmp_path, seed=5, args=['--single-process'])
    stamps = sorted(second)
    assert np.all(np.diff(stamps) == 1_000_000), 'the outside reader missed joint states'
    # The client joins whenever discovery completes: compare every step both runs recorded.
    common = sorted(s for s in set(first) & set(second) if 1.0e9 <= s <= END_NS)
    assert len(common) > 2000
    start = first[common[0]]
    assert np.linalg.norm(np.subtract(first[common[-1]], start)) > 0.05   # it moved
    for stamp in common:
        assert first[stamp] == second[stamp], stamp


def node_command(module):
    return [sys.executable, '-m', module, '--ros-args', '-p', 'lockstep_timeout_s:=0.05',
            '-p', 'command_hold_steps:=10']


def test_a_killed_controller_gives_misses_then_the_safe_stop(client_for):
    domain = isolated_domain_id()
    modules = ('adept_sim.sim_node', 'adept_sim.ft_sensor_node', 'adept_nac.controller_node')
    graphs = [GraphProcess(domain_id=domain, command=node_command(m)[:3]
                           + (node_command(m)[3:] if m == 'adept_sim.sim_node' else []))
              for m in modules]
    try:
        for graph in graphs:
            graph.start()
        client = client_for(domain)
        sim = '/adept_sim'

        def running():      # the controller answers (a miss under load is allowed here)
            return client.diagnostics.get(sim, {}).get('_message', '').startswith('running')
        assert wait_for(running, client, TIMEOUT_S), client.diagnostics.get(sim)
        os.killpg(graphs[2].process.pid, signal.SIGKILL)

        def stopped():
            status = client.diagnostics.get(sim, {})
            return status.get('safe_stop') == 'True' and int(status.get('misses', 0)) > 10
        assert wait_for(stopped, client, TIMEOUT_S), client.diagnostics.get(sim)

        # bad commands are rejected and counted
        from sensor_msgs.msg import JointState
        bad = [JointState(name=['joint1', 'joint2', 'joint3', 'joint4'],
                          effort=[0.0, float('nan'), 0.0, 0.0]),
               JointState(name=['a', 'b', 'c', 'd'], effort=[0.0] * 4),
               JointState(name=['joint1', 'joint2', 'joint3'], effort=[0.0] * 3)]
        for msg in bad:
            client.command_pub.publish(msg)
        assert wait_for(lambda: int(client.diagnostics[sim].get('rejected_commands', 0)) >= 3,
                        client, TIMEOUT_S), client.diagnostics[sim]
        assert client.diagnostics[sim]['safe_stop'] == 'True'
    finally:
        for graph in graphs:
            graph.stop()


def test_bringup_says_which_child_died(tmp_path, client_for):
    log = tmp_path / 'bringup.log'
    domain = isolated_domain_id()
    graph = GraphProcess(domain_id=domain, log_path=str(log))
    with graph:
        client = client_for(domain)
        # The controller is up once its latched mode is seen.
        assert wait_for(lambda: client.controller_mode is not None, client, TIMEOUT_S)
        subprocess.run(['pkill', '-KILL', '-P', str(graph.process.pid), '-f',
                        'controller_node'], check=True)
        graph.process.wait(timeout=30)
    assert graph.process.returncode == 1
    assert 'nac_controller exited with code -9; stopping the others' in log.read_text()


def test_nac_through_the_graph_settles_on_the_attractor():
    domain = isolated_domain_id()
    with GraphProcess(domain_id=domain):         # nac is the default mode
        client = make_client(domain)
        try:
            assert wait_for(lambda: client.joint_state is not None
                            and client.attractor_pub.get_subscription_count() > 0,
                            client, TIMEOUT_S)
            target = client.tip_pose() + np.array([0.02, -0.01, 0.005, 0.1])
            client.send_attractor(target)

            # At this pose J1/J2 stiction over the servo gains leaves up to ~0.55 mm (claim 1
            # is shown at its own pose in test_nac_claims); here: NAC works through the graph.
            def settled():
                position, yaw = pose_errors(client.tip_pose(), target)
                return (position < 1.0e-3 and yaw < math.radians(0.2)
                        and float(np.max(np.abs(client.joint_state[1]))) < 1e-3)
            assert wait_for(settled, client, TIMEOUT_S), (pose_errors(client.tip_pose(), target),
                                                          client.diagnostics)
        finally:
            client.close()


def test_nac_presses_on_a_plate_with_the_spring_force(tmp_path):
    # plate top 5 mm below the home TCP, attractor 10 mm into it: K_z (3000 N/m) * 10 mm
    params = tmp_path / 'press.yaml'
    params.write_text("""adept_sim:
  ros__parameters:
    plate: [0.425, 0.375, 0.205, 0.1, 0.1, 0.01]
nac_controller:
  ros__parameters:
    initial_target: [0.425, 0.375, 0.195, 1.5707963]
""")
    domain = isolated_domain_id()
    with GraphProcess(domain_id=domain, args=['--params-file', str(params)]):
        client = make_client(domain)
        try:
            assert wait_for(lambda: client.stamp_ns is not None and client.stamp_ns > 3e9
                            and client.wrench is not None, client, TIMEOUT_S)
            forces = []
            assert wait_for(lambda: forces.append(client.wrench[2]) or len(forces) > 50,
                            client, TIMEOUT_S)
        finally:
            client.close()
    assert np.mean(forces) == pytest.approx(30.0, rel=0.05)
    assert np.ptp(forces) < 0.05 * np.mean(forces)


def _rss_kb(pid: int) -> int:
    with open(f'/proc/{pid}/status') as status:
        return next(int(line.split()[1]) for line in status if line.startswith('VmRSS:'))


def test_the_single_process_graph_does_not_grow_with_the_steps():
    # Every lockstep message of the intra-process bus was once kept alive (a reference
    # cycle through numpy views of its bytes): 3.7 kB per step, 6.5 MB per wall second.
    domain = isolated_domain_id()
    args = ['--single-process', '--params-file', str(share_file('config/joint_control.yaml'))]
    with GraphProcess(domain_id=domain, args=args) as graph:
        client = make_client(domain, lockstep_topics=False)
        try:
            def step():
                return int(client.diagnostics.get('/adept_sim', {}).get('step', 0))
            assert wait_for(lambda: step() > 3000, client, TIMEOUT_S), 'the graph did not run'
            first_step, first_kb = step(), _rss_kb(graph.process.pid)
            assert wait_for(lambda: step() > first_step + 5000, client, TIMEOUT_S)
            last_step, last_kb = step(), _rss_kb(graph.process.pid)
        finally:
            client.close()
    grown_kb_per_1000 = (last_kb - first_kb) / (last_step - first_step) * 1000
    assert grown_kb_per_1000 < 200, f'{grown_kb_per_1000:.0f} kB per 1000 steps'


HARNESS = """
import sys, time
from assembly_rigs.graph import GraphProcess
graph = GraphProcess(domain_id=int(sys.argv[1]), args=sys.argv[2:])
graph.start()
print(graph.process.pid, flush=True)
time.sleep(600)
"""


def group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.parametrize('args', [[], ['--single-process']], ids=['separate', 'single'])
def test_a_graph_stops_itself_when_its_harness_is_killed(args, client_for):
    # A campaign terminating its worker, a test runner killed: the graph (its own process
    # group, so that Ctrl-C reaches the harness first) must not run on without it.
    domain = isolated_domain_id()
    harness = subprocess.Popen([sys.executable, '-c', HARNESS, str(domain), *args],
                               stdout=subprocess.PIPE, text=True)
    pgid = None
    try:
        pgid = int(harness.stdout.readline())
        client = client_for(domain)
        assert wait_for(lambda: int(client.diagnostics.get('/adept_sim', {}).get('step', 0))
                        > 100, client, TIMEOUT_S), 'the graph did not start'
        harness.kill()
        harness.wait()
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and group_alive(pgid):
            time.sleep(0.1)
        assert not group_alive(pgid), 'the graph ran on after its harness was killed'
    finally:
        harness.kill()
        if pgid is not None and group_alive(pgid):
            os.killpg(pgid, signal.SIGKILL)


def test_a_graph_that_cannot_start_is_reported_at_once(tmp_path):
    # Waiting on a graph that has ended: the caller learns it at once, with the node's reason
    # from the graph's log (demo, campaigns), not after the start's two minutes.
    from assembly_rigs.demo import why_it_ended
    from assembly_rigs.graph import GraphExited, start_assembly, wait_result
    params = tmp_path / 'bad.yaml'
    params.write_text('adept_sim:\n  ros__parameters:\n    clock_period_steps: 0\n')
    log = tmp_path / 'graph.log'
    domain = isolated_domain_id()
    with GraphProcess(domain_id=domain, args=['--params-file', str(params)],
                      log_path=str(log)) as graph:
        client = make_client(domain, lockstep_topics=False)
        try:
            start = time.monotonic()
            with pytest.raises(GraphExited, match=r'the graph exited \(code 1\) before the '
                               'assembly started'):
                start_assembly(client, '/assembly/start_peg_in_hole', 120.0, graph)
            assert time.monotonic() - start < 30.0
            with pytest.raises(GraphExited, match="before the assembly's result"):
                wait_result(client, 60.0, graph)
        finally:
            client.close()
    reason = why_it_ended(str(log))
    assert 'adept_sim: cannot start' in reason and 'clock_period_steps' in reason, reason
    assert 'bringup: adept_sim exited with code 1' in reason, reason
