"""demo: the main job. A full assembly through the real node graph, recorded, with its result.

bringup starts adept_sim (with the task's fixture), ft_sensor, nac_controller,
assembly_supervisor and bag_recorder (one MCAP file per assembly) as separate processes in
an isolated ROS domain; the demo calls /assembly/start_<task>, waits for /assembly/result,
prints it and the bag, and exits 0 only when the part is assembled. The same function is
the graph trial of campaigns (run_graph_trial).
"""

import argparse
import json
import os
from pathlib import Path
import sys
import tempfile
import time

from adept_common import registry
from adept_common.params import ParamError
from adept_common.resources import ResourceNotFound, share_file
from assembly_records.bag import bag_info
from assembly_rigs.graph import (complete_bags, GraphExited, GraphProcess, isolated_domain_id,
                                 make_client, start_assembly, wait_bags, wait_recorder,
                                 wait_result)
from assembly_rigs.trial import ros_values, validate

# The main job's assembly (README's `make demo`).
DEFAULT_TASK = 'peg_in_hole'


def parse_assignments(items: list) -> dict:
    """{name: value} of NAME=VALUE items; values read as JSON when they parse, else text."""
    values = {}
    for item in items or []:
        name, sep, text = item.partition('=')
        if not sep or not name:
            raise ParamError(f"'{item}' is not NAME=VALUE")
        try:
            values[name] = json.loads(text)
        except json.JSONDecodeError:
            values[name] = text
    return values


def overrides_file(folder: str, task: str, *, seed: int, values: dict,
                   bag_dir: str = None) -> str:
    """Write the graph's parameter overrides (seed, task variants, assembly parameters)."""
    fixture_values, assembly_values = ros_values(task, values)
    path = os.path.join(folder, 'overrides.yaml')
    lines = ['/**:', '  ros__parameters:', f'    seed: {int(seed)}',
             'adept_sim:', '  ros__parameters:', f'    task: {task}']
    lines += [f'    {task}.{k}: {json.dumps(v)}' for k, v in fixture_values.items()]
    if assembly_values:
        lines += ['assembly_supervisor:', '  ros__parameters:']
        lines += [f'    {task}.{k}: {json.dumps(v)}' for k, v in assembly_values.items()]
    if bag_dir is not None:
        lines += ['bag_recorder:', '  ros__parameters:',
                  f'    output: {json.dumps(os.path.abspath(bag_dir))}',
                  '    per_assembly: true']
    with open(path, 'w') as f:
        f.write('\n'.join(lines) + '\n')
    return path


def summary(result: dict, out=sys.stdout) -> None:
    """Print the result as a short table (the common fields, then the figures), then JSON."""
    rows = [('task', f"{result['task']} (seed {result['seed']})"),
            ('controller / RCC', f"{result['controller']} / {result.get('rcc', '')}"),
            ('strategy', result.get('strategy') or '-'),
            ('outcome', result['outcome'] + (f": {result['reason']}" if result['reason']
                                             else '')),
            ('total time (sim)', f"{result['total_time_s']:.1f} s")]
    for name, value in result.get('figures', {}).items():
        if name == 'time_per_state_s':
            continue
        if isinstance(value, dict):
            value = ', '.join(f'{k} {v}' for k, v in value.items())
        rows.append((name.replace('_', ' '), str(value)))
    for name, value in rows:
        print(f'{name:<26}{value}', file=out)
    print(json.dumps(result), file=out)


def task_config(task: str) -> list:
    """Return bringup's --params-file of config/<task>.yaml, when the package has one."""
    try:
        return ['--params-file', str(share_file(f'config/{task}.yaml'))]
    except ResourceNotFound:
        return []


def run(task: str = DEFAULT_TASK, *, seed: int = 0, values: dict = None,
        single_process: bool = False, timeout_s: float = 900.0, log_path: str = None,
        bag_dir: str = None) -> dict:
    """Bring the graph up, run one assembly, return its result (None: none came).

    bag_dir: record the assembly there (bag_recorder in per-assembly mode). The result gets
    `assembly_wall_s`, the wall time from the start's answer to the result.
    """
    values = dict(values or {})
    validate(task, values)
    with tempfile.TemporaryDirectory(prefix='fga_demo_') as folder:
        args = task_config(task) + ['--params-file', overrides_file(
            folder, task, seed=seed, values=values, bag_dir=bag_dir)]
        if single_process:
            args.append('--single-process')
        if bag_dir is not None:
            args.append('--record')
        domain = isolated_domain_id()
        log = log_path or os.path.join(folder, 'graph.log')
        with GraphProcess(domain_id=domain, args=args, log_path=log) as graph:
            client = make_client(domain, lockstep_topics=False)
            try:
                before = set(complete_bags(bag_dir)) if bag_dir and os.path.isdir(bag_dir) \
                    else set()
                try:
                    if bag_dir is not None:     # a recording from the assembly's first step
                        wait_recorder(client, 60.0, graph)
                    print(start_assembly(client, f'/assembly/start_{task}', 120.0, graph),
                          flush=True)
                    started = time.monotonic()
                    result = wait_result(client, timeout_s, graph)
                except GraphExited as error:
                    raise GraphExited(f'{error}: {why_it_ended(log)}') from None
                if result is not None:
                    # From the start's answer to the result: the configuring steps too.
                    result['assembly_wall_s'] = round(time.monotonic() - started, 2)
                if result is not None and bag_dir is not None:
                    # The recorder closes the assembly's file on the result: let it finish.
                    wait_bags(bag_dir, 1, client, 60.0, exclude=before)
                return result
            finally:
                client.close()


def why_it_ended(log_path: str) -> str:
    """Return the lines of a graph's log that say why it ended (a node that could not start)."""
    try:
        lines = Path(log_path).read_text(errors='replace').splitlines()
    except OSError:
        return 'no log'
    reasons = [line for line in lines if 'cannot start' in line or line.startswith('bringup:')]
    return '; '.join(reasons[-3:] or lines[-3:]) or 'an empty log'


def run_graph_trial(task: str, seed: int, values: dict = None, *,
                    timeout_s: float = 900.0, single_process: bool = False) -> dict:
    """Run a campaign trial through a real graph in its own ROS domain (no recording)."""
    start = time.monotonic()
    result = run(task, seed=seed, values=values, timeout_s=timeout_s,
                 single_process=single_process)
    if result is None:
        raise RuntimeError(f'no result within {timeout_s:g} s')
    result['wall_time_s'] = round(time.monotonic() - start, 1)
    return result


def main(argv=None) -> None:
    """Entry point of the demo executable."""
    parser = argparse.ArgumentParser(prog='demo', description=__doc__.splitlines()[0])
    parser.add_argument('--task', default=DEFAULT_TASK,
                        help=f"registered assembly ({', '.join(registry.names())})")
    parser.add_argument('--seed', type=int, default=0, help='trial seed (default 0)')
    parser.add_argument('--set', action='append', metavar='NAME=VALUE', default=[],
                        help='a <task>.* parameter without the prefix, e.g. layers=3 or '
                        'strategy=improved (repeatable)')
    parser.add_argument('--single-process', action='store_true')
    parser.add_argument('--bag-dir', default='bags', help="where the run's MCAP goes "
                        "(default ./bags; '' to not record)")
    args = parser.parse_args(argv)
    try:
        values = parse_assignments(args.set)
        if args.task not in registry.names():
            raise ParamError(f"unknown task '{args.task}'; registered: "
                             f"{', '.join(registry.names())}")
        validate(args.task, values)
    except (ParamError, registry.RegistryError) as error:
        print(f'demo: {error}', file=sys.stderr)
        sys.exit(2)
    bag_dir = args.bag_dir or None
    before = set(Path(bag_dir).glob('*.mcap')) if bag_dir and Path(bag_dir).is_dir() else set()
    try:
        result = run(args.task, seed=args.seed, values=values,
                     single_process=args.single_process, bag_dir=bag_dir)
    except RuntimeError as error:          # the graph ended, or the assembly did not start
        print(f'demo: {error}', file=sys.stderr)
        sys.exit(1)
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
