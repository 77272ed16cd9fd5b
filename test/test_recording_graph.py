"""Recording the real graph, replaying it, re-recording the replay; signals and recovery."""

import os
import signal
import subprocess
import sys

import pytest

from assembly_records.bag import bag_info, BagError, read_messages, recover
from assembly_rigs.graph import (GraphProcess, isolated_domain_id, isolated_env,
                                 make_client, wait_for)

pytestmark = pytest.mark.graph

TOPICS = '/(joint_states|ft_sensor/wrench|nac/state|scene/markers|assembly/state)'


def recorder_command(folder, name, *, sim_time: bool) -> list:
    return [sys.executable, '-m', 'assembly_records.recorder_node', '--ros-args',
            '-r', f'__node:=recorder_{name}',
            '-p', f'output:={folder}', '-p', f'name:={name}', '-p', f'regex:={TOPICS}',
            '-p', 'discovery_period_s:=0.2', '-p', f'use_sim_time:={str(sim_time).lower()}']


def by_topic(path) -> dict:
    topics = {}
    for message in read_messages(path):
        topics.setdefault(message.topic, []).append(message.data)
    return topics


def only_bag(folder):
    bags = sorted(folder.glob('*.mcap'))
    assert len(bags) == 1, bags
    return bags[0]


def test_record_replay_rerecord_gives_the_same_messages(tmp_path):
    first = tmp_path / 'first'
    params = tmp_path / 'recorder.yaml'
    params.write_text(f"""bag_recorder:
  ros__parameters:
    output: {first}
    regex: '{TOPICS}'
    discovery_period_s: 0.2
""")
    domain = isolated_domain_id()
    with GraphProcess(domain_id=domain, args=['--record', '--params-file', str(params)],
                      log_path=str(tmp_path / 'graph.log')):
        client = make_client(domain, lockstep_topics=False)
        try:
            def step():
                return int(client.diagnostics.get('/adept_sim', {}).get('step', 0))
            assert wait_for(lambda: step() > 2500, client, 90.0), 'the graph did not run'

            def recorder_took():      # the recorder may join late on a loaded machine
                return int(client.diagnostics.get('/bag_recorder', {}).get('received', 0))
            # /joint_states, /ft_sensor/wrench and /nac/state each 1 kHz: 2000+ joint states
            assert wait_for(lambda: recorder_took() > 6000, client, 90.0), \
                client.diagnostics.get('/bag_recorder')
        finally:
            client.close()
    # bringup stopped with SIGINT: the recorder finished its file.
    original = only_bag(first)
    info = bag_info(original)
    assert info['topics']['/joint_states']['count'] > 1500
    assert info['topics']['/assembly/state']['durability'] == 'transient_local'
    # Markers every 33 steps: 1/33 of the joint states' rate (each rate is count over the
    # bag's duration; in a 2.5 s bag its edges weigh too much to compare with 30.3 Hz).
    rates = {t: info['topics'][t]['rate_hz'] for t in ('/scene/markers', '/joint_states')}
    assert rates['/scene/markers'] / rates['/joint_states'] == pytest.approx(1 / 33, rel=0.1)
    # Sim-time log times: 1 kHz joint states 1 ms of sim time apart, on average.
    times = [m.log_time_ns for m in read_messages(original, topics=['/joint_states'])]
    assert (times[-1] - times[0]) / (len(times) - 1) == pytest.approx(1e6, rel=0.05)

    second, killed = tmp_path / 'second', tmp_path / 'killed'
    domain = isolated_domain_id()
    env = isolated_env(domain)
    logs = [open(tmp_path / f'{n}.log', 'w') for n in ('b', 'c', 'player')]
    recorders = [subprocess.Popen(recorder_command(second, 'replay', sim_time=False),
                                  env=env, stdout=logs[0], stderr=subprocess.STDOUT),
                 subprocess.Popen(recorder_command(killed, 'killed', sim_time=False),
                                  env=env, stdout=logs[1], stderr=subprocess.STDOUT)]
    player = subprocess.Popen([sys.executable, '-m', 'assembly_records.player_node',
                               '--ros-args', '-p', f'bag:={original}', '-p', 'delay_s:=3.0',
                               '-p', 'clock:=false'], env=env, stdout=logs[2],
                              stderr=subprocess.STDOUT)
    expected = info['messages']
    client = make_client(domain, lockstep_topics=False)
    try:
        assert player.wait(timeout=120) == 0

        def received():             # the replay recorder has every message the bag holds
            status = client.diagnostics.get('/recorder_replay', {})
            return int(status.get('received', 0)) >= expected
        assert wait_for(received, client, 30.0), client.diagnostics.get('/recorder_replay')
        recorders[0].send_signal(signal.SIGTERM)
        assert recorders[0].wait(timeout=30) == 0
        recorders[1].send_signal(signal.SIGKILL)
        recorders[1].wait(timeout=30)
    finally:
        client.close()
        for process in recorders + [player]:
            if process.poll() is None:
                process.kill()
                process.wait()
        for log in logs:
            log.close()
    replayed = by_topic(only_bag(second))           # SIGTERM: a complete file
    recorded = by_topic(original)
    assert set(replayed) == set(recorded)
    for topic, messages in recorded.items():
        assert replayed[topic] == messages, topic
    # SIGKILL: the file is refused, its complete chunks recovered, in order, with no gap.
    # (Where they start is discovery's business: on a slow machine that recorder matched
    # the player after its first messages.)
    cut = only_bag(killed)
    with pytest.raises(BagError, match='bag recover'):
        list(read_messages(cut))
    result = recover(cut, tmp_path / 'recovered.mcap')
    joints = by_topic(tmp_path / 'recovered.mcap').get('/joint_states', [])
    assert 0 < result['messages'] and joints
    first = recorded['/joint_states'].index(joints[0])
    assert joints == recorded['/joint_states'][first:first + len(joints)]
    assert os.path.getsize(tmp_path / 'recovered.mcap') > 0
