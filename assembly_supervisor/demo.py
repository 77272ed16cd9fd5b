"""demo: the main job. A full peg-in-hole assembly through the real node graph, with a result.

bringup starts adept_sim (with the peg-in-hole fixture), ft_sensor, nac_controller (NAC) and
assembly_supervisor as separate processes in an isolated ROS domain; the demo calls
/assembly/start_peg_in_hole, waits for /assembly/result, prints it and exits 0 only when the
peg is assembled.
"""

import argparse
import json
import os
import sys
import tempfile

from adept_nac.resources import share_file
from assembly_supervisor.graph import (GraphProcess, isolated_domain_id, make_client,
                                       start_assembly, wait_result)
from assembly_supervisor.peg_in_hole import STRATEGIES


def overrides_file(folder: str, *, seed: int, layers: int, strategy: str) -> str:
    """Write the demo's parameter overrides (task seed and size, strategy) to a file."""
    path = os.path.join(folder, 'demo_overrides.yaml')
    with open(path, 'w') as f:
        f.write('adept_sim:\n  ros__parameters:\n'
                f'    task_seed: {int(seed)}\n    task_layers: {int(layers)}\n'
                'assembly_supervisor:\n  ros__parameters:\n'
                f'    peg_in_hole.strategy: {strategy}\n')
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
        single_process: bool = False, timeout_s: float = 900.0, log_path: str = None) -> dict:
    """Bring the graph up, run one assembly, return its result (None: none came)."""
    with tempfile.TemporaryDirectory(prefix='fga_demo_') as folder:
        args = ['--params-file', str(share_file('config/peg_in_hole.yaml')),
                '--params-file', overrides_file(folder, seed=seed, layers=layers,
                                                strategy=strategy)]
        if single_process:
            args.append('--single-process')
        domain = isolated_domain_id()
        with GraphProcess(domain_id=domain, args=args, log_path=log_path):
            client = make_client(domain, lockstep_topics=False)
            try:
                print(start_assembly(client, '/assembly/start_peg_in_hole', 120.0),
                      flush=True)
                return wait_result(client, timeout_s)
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
    args = parser.parse_args(argv)
    result = run(seed=args.seed, layers=args.layers, strategy=args.strategy,
                 single_process=args.single_process)
    if result is None:
        print('demo: no result within the time limit')
        sys.exit(1)
    summary(result)
    print('demo: assembled' if result['success'] else f"demo: NOT assembled ({result['outcome']})")
    sys.exit(0 if result['success'] else 1)


if __name__ == '__main__':
    main()
