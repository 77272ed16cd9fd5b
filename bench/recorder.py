"""Recorder and player under the graph's full load: drops, CPU share, size, replay lateness.

bringup --record (every topic, sim-time log times) runs the graph in free space with NAC
until `--sim-seconds` of sim time; drops are counted on the lockstep topics, which carry one
message per step (a missing header stamp in the recorded sequence is a drop). The
recorder's CPU share comes from /proc. Then bag_player replays the bag at rate 1 and reports
its lateness against the recorded schedule (target p99 < 2 ms). Prints a table, then one
JSON line.
"""

import argparse
import json
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time

from rclpy.serialization import deserialize_message

from assembly_records.bag import bag_info, message_class, read_messages
from assembly_rigs.graph import (GraphProcess, isolated_domain_id, isolated_env,
                                 make_client, wait_for)

LOCKSTEP = ('/joint_states', '/ft_sensor/raw', '/ft_sensor/wrench', '/joint_commands',
            '/nac/state', '/nac/virtual_wrench')
TICKS = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pattern: str) -> dict:
    """CPU seconds (user + system) of the processes whose command line matches."""
    result = {}
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            cmdline = Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ').decode()
            if not re.search(pattern, cmdline):
                continue
            fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
            result[int(pid)] = (int(fields[11]) + int(fields[12])) / TICKS
        except OSError:
            continue
    return result


def drops(path) -> dict:
    """Per lockstep topic: recorded messages and missing step stamps."""
    out = {}
    for topic in LOCKSTEP:
        stamps = []
        cls = None
        for message in read_messages(path, topics=[topic]):
            cls = cls or message_class(message.type_name)
            msg = deserialize_message(message.data, cls)
            stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        if not stamps:
            continue
        unique = sorted(set(stamps))
        expected = (unique[-1] - unique[0]) // 1_000_000 + 1
        out[topic] = {'recorded': len(stamps), 'missing': expected - len(unique)}
    return out


def main(argv=None) -> None:
    """Run the benchmark."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sim-seconds', type=float, default=60.0)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='fga_bench_rec_') as folder:
        params = Path(folder) / 'record.yaml'
        params.write_text(f'bag_recorder:\n  ros__parameters:\n    output: {folder}/bags\n')
        domain = isolated_domain_id()
        with GraphProcess(domain_id=domain, args=['--record', '--params-file', str(params)]):
            client = make_client(domain, lockstep_topics=False)
            try:
                def step():
                    return int(client.diagnostics.get('/adept_sim', {}).get('step', 0))
                assert wait_for(lambda: step() > 100, client, 60.0), 'graph did not start'
                wall0 = time.monotonic()
                cpu0 = cpu_seconds(r'recorder_node')
                graph0 = cpu_seconds(r'assembly_supervisor|adept_sim|adept_nac')
                steps0 = step()
                target = steps0 + int(args.sim_seconds * 1000)
                assert wait_for(lambda: step() >= target, client, args.sim_seconds * 20), \
                    'the graph stalled'
                wall = time.monotonic() - wall0
                cpu1 = cpu_seconds(r'recorder_node')
                graph1 = cpu_seconds(r'assembly_supervisor|adept_sim|adept_nac')
                steps = step() - steps0
            finally:
                client.close()
        recorder_cpu = sum(cpu1.get(p, 0.0) - cpu0.get(p, 0.0) for p in cpu1)
        graph_cpu = sum(graph1.get(p, 0.0) - graph0.get(p, 0.0) for p in graph1)
        bag = sorted(Path(folder, 'bags').glob('*.mcap'))[0]
        info = bag_info(bag)
        lost = drops(bag)
        # Replay at rate 1: the player logs its lateness at the end.
        player = subprocess.run(
            [sys.executable, '-m', 'assembly_supervisor.player_node', '--ros-args',
             '-p', f'bag:={bag}', '-p', 'delay_s:=1.0'],
            env=isolated_env(isolated_domain_id()), capture_output=True, text=True,
            timeout=info['duration_s'] * 3 + 120)
        found = re.search(r'median ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms',
                          player.stdout + player.stderr)
        lateness = [float(v) for v in found.groups()] if found else [float('nan')] * 3
    minutes = info['duration_s'] / 60.0
    figures = {
        'sim_seconds': round(info['duration_s'], 1), 'wall_seconds': round(wall, 1),
        'steps_per_s': round(steps / wall, 1), 'messages': info['messages'],
        'topics': len(info['topics']),
        'drops': sum(v['missing'] for v in lost.values()),
        'recorder_cpu_share': round(recorder_cpu / wall, 3),
        'recorder_share_of_graph_cpu': round(recorder_cpu / max(graph_cpu, 1e-9), 3),
        'mb_per_sim_minute': round(info['size_bytes'] / 1e6 / max(minutes, 1e-9), 2),
        'mb_per_wall_minute': round(info['size_bytes'] / 1e6 / (wall / 60.0), 2),
        'replay_median_ms': lateness[0], 'replay_p99_ms': lateness[1],
        'replay_max_ms': lateness[2]}
    print(f"{'topic':<24}{'recorded':>10}{'missing':>9}")
    for topic, v in lost.items():
        print(f"{topic:<24}{v['recorded']:>10}{v['missing']:>9}")
    print()
    for name, value in figures.items():
        print(f'{name:<30}{value}')
    print(f"targets: drops 0 ({'met' if figures['drops'] == 0 else 'NOT met'}), replay p99 "
          f"< 2 ms ({'met' if lateness[1] < 2.0 else 'NOT met'})")
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
