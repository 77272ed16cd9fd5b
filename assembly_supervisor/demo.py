"""demo: the main job. A full peg-in-hole assembly through the real node graph, recorded.

bringup starts adept_sim (with the peg-in-hole fixture), ft_sensor, nac_controller (NAC),
assembly_supervisor and bag_recorder (one MCAP file per assembly) as separate processes in
an isolated ROS domain; the demo calls /assembly/start_peg_in_hole, waits for
/assembly/result, prints it and the bag, and exits 0 only when the peg is assembled.
"""

import argparse
import json
import os
from pathlib import Path
import sys
import tempfile

from adept_nac.resources import share_file
from assembly_supervisor.bag import bag_info
from assembly_supervisor.graph import (complete_bags, GraphProcess, isolated_domain_id,
                                       make_client, start_assembly, wait_bags, wait_result)
from assembly_supervisor.peg_in_hole import STRATEGIES


def overrides_file(folder: str, *, seed: int, layers: int, strategy: str,
                   bag_dir: str = None) -> str:
    """Write the demo's parameter overrides (task seed and size, strategy, bags) to a file."""
    path = os.path.join(folder, 'demo_overrides.yaml')
    with open(path, 'w') as f:
        f.write('adept_sim:\n  ros__parameters:\n'
                f'    task_seed: {int(seed)}\n    task_layers: {int(layers)}\n'
                'assembly_supervisor:\n  ros__parameters:\n'
                f'    peg_in_hole.strategy: {strategy}\n')
        if bag_dir is not None:
            f.write('bag_recorder:\n  ros__parameters:\n'
                    f'    output: {json.dumps(os.path.abspath(bag_dir))}\n'
                    '    per_assembly: true\n')
    return path


def summary(result: dict, out=sys.stdout) -> None:
    """Print the result as a short table, then as the JSON object."""
    figures = result.get('figures', {})
    rows = [('task', f"{result['task']} (seed {result['seed']})"),
            ('controller / strategy', f"{result['controller']} / {result['strategy']}"),
            ('outcome', result['outcome'] + (f": {result['reason']}" if result['reason']
                                             else '')),
            ('total time (sim)', f"{result['total_time_s']:.1f} s"),
            ('boundary location', f"{figures.get('boundary_location_s', 0.0):.1f} s"),
            ('search per layer', ', '.join(f'S{k} {v:.1f} s' for k, v in
                                           figures.get('search_time_per_layer_s', {}).items())),
            ('false events recovered', str(figures.get('false_events_recovered'))),
            ('peak force', f"{figures.get('peak_force_n', 0.0):.0f} N")]
    for name, value in rows:
        print(f'{name:<24}{value}', file=out)
    print(json.dumps(result), file=out)


def run(*, seed: int = 0, layers: int = 6, strategy: str = 'thesis',
        single_process: bool = False, timeout_s: float = 900.0, log_path: str = None,
        bag_dir: str = None) -> dict:
    """Bring the graph up, run one assembly, return its result (None: none came).

    bag_dir: record the assembly there (bag_recorder in per-assembly mode).
    """
    with tempfile.TemporaryDirectory(prefix='fga_demo_') as folder:
        args = ['--params-file', str(share_file('config/peg_in_hole.yaml')),
                '--params-file', overrides_file(folder, seed=seed, layers=layers,
                                                strategy=strategy, bag_dir=bag_dir)]
        if single_process:
            args.append('--single-process')
        if bag_dir is not None:
            args.append('--record')
        domain = isolated_domain_id()
        with GraphProcess(domain_id=domain, args=args, log_path=log_path):
            client = make_client(domain, lockstep_topics=False)
            try:
                before = set(complete_bags(bag_dir)) if bag_dir and os.path.isdir(bag_dir) \
                    else set()
                print(start_assembly(client, '/assembly/start_peg_in_hole', 120.0),
                      flush=True)
                result = wait_result(client, timeout_s)
                if result is not None and bag_dir is not None:
                    # The recorder closes the assembly's file on the result: let it finish.
                    wait_bags(bag_dir, 1, client, 60.0, exclude=before)
                return result
            finally:
                client.close()


def main(argv=None) -> None:
    """Entry point of the demo executable."""
    parser = argparse.ArgumentParser(prog='demo', description=__doc__.splitlines()[0])
    parser.add_argument('--single-process', action='store_true')
    parser.add_argument('--seed', type=int, default=0, help='task seed (default 0)')
    parser.add_argument('--layers', type=int, default=6, choices=range(1, 7),
                        help='number of layers (default 6)')
    parser.add_argument('--strategy', default='thesis', choices=STRATEGIES)
    parser.add_argument('--bag-dir', default='bags', help="where the run's MCAP goes "
                        "(default ./bags; '' to not record)")
    args = parser.parse_args(argv)
    bag_dir = args.bag_dir or None
    before = set(Path(bag_dir).glob('*.mcap')) if bag_dir and Path(bag_dir).is_dir() else set()
    result = run(seed=args.seed, layers=args.layers, strategy=args.strategy,
                 single_process=args.single_process, bag_dir=bag_dir)
    if result is None:
        print('demo: no result within the time limit')
        sys.exit(1)
    summary(result)
    if bag_dir:
        bags = sorted(set(Path(bag_dir).glob('*.mcap')) - before)
        for bag in bags:
            info = bag_info(bag)
            print(f"recorded {bag}: {info['messages']} messages, {len(info['topics'])} "
                  f"topics, {info['duration_s']:.1f} s, {info['size_bytes'] / 1e6:.1f} MB "
                  f'(bag info / plot / render / redrive {bag})')
        if not bags:
            print(f'demo: no bag was written in {bag_dir}')
            sys.exit(1)
    print('demo: assembled' if result['success'] else f"demo: NOT assembled ({result['outcome']})")
    sys.exit(0 if result['success'] else 1)


if __name__ == '__main__':
    main()
