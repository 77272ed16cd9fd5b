"""Where an assembly step goes: the shared cores offline and through the one-process graph.

One seeded trial offline (assembly_rigs.trial.run_offline), then the same task through
bringup --single-process (assembly_rigs.demo.run), each with wall timers around the cores
both run (bench/step_timers.py: physics, AdeptWorld.step, ControllerCycle.step,
SupervisorCore.step, FtProcessor.process) over the assembly, from its start to its result.
Per sim step: each core's time, their sum, and the rest (the offline loop's glue; the
graph's messaging, node callbacks and executor). Also the cyclic garbage collector's
collections and pauses, and the live objects it tracks at the end (a heap that grows with
the steps shows there). The graph's trial is not the offline one (it starts on another
step). A diagnostic, not in `make bench`; prints a table, then one JSON line.
"""

import argparse
import glob
import json
import os
from pathlib import Path
import sys
import tempfile

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

import step_timers  # noqa: E402 - the bench folder is not a package

SITECUSTOMIZE = f"""import sys
sys.path.insert(0, {str(BENCH)!r})
import step_timers
step_timers.install_from_env()
"""


def offline(task: str, seed: int, values: dict) -> tuple:
    """Run the trial offline in this process with the timers; return (result, report)."""
    from assembly_rigs.trial import run_offline
    timers = step_timers.install()
    result, _ = run_offline(task, seed, values)
    return result, timers.report()


def graph(task: str, seed: int, values: dict) -> tuple:
    """Run the task through bringup --single-process with the timers in its process."""
    from assembly_rigs import demo
    with tempfile.TemporaryDirectory(prefix='fga_step_profile_') as folder:
        Path(folder, 'sitecustomize.py').write_text(SITECUSTOMIZE)
        saved = {name: os.environ.get(name) for name in ('PYTHONPATH', step_timers.ENV)}
        os.environ['PYTHONPATH'] = os.pathsep.join(
            [folder] + ([saved['PYTHONPATH']] if saved['PYTHONPATH'] else []))
        os.environ[step_timers.ENV] = str(Path(folder, 'profile'))
        try:
            result = demo.run(task, seed=seed, values=values, single_process=True)
        finally:
            for name, value in saved.items():
                if value is None:
                    os.environ.pop(name, None)
                else:
                    os.environ[name] = value
        reports = [json.loads(Path(p).read_text())
                   for p in glob.glob(str(Path(folder, 'profile.*.json')))]
    timed = [r for r in reports if 'steps' in r]
    return result, (timed[0] if timed else {'error': 'the graph wrote no profile'})


def main(argv=None) -> None:
    """Run both, print the table and the JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--task', default='peg_in_hole')
    parser.add_argument('--seed', type=int, default=8)
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='a task parameter (JSON value), repeatable; default layers=2')
    args = parser.parse_args(argv)
    values = {'layers': 2} if args.task == 'peg_in_hole' and not args.set else {}
    for item in args.set:
        name, _, text = item.partition('=')
        try:
            values[name] = json.loads(text)
        except json.JSONDecodeError:
            values[name] = text
    runs = {}
    for name, run in (('offline', offline), ('graph', graph)):
        result, report = run(args.task, args.seed, values)
        runs[name] = {'outcome': (result or {}).get('outcome', 'no result'),
                      'sim_s': (result or {}).get('total_time_s'), **report}
        if 'error' in report:
            sys.exit(f'{name}: {report["error"]}')
    print(f'{args.task} seed {args.seed} {json.dumps(values)}: offline '
          f"{runs['offline']['outcome']} in {runs['offline']['sim_s']} s, graph (one process) "
          f"{runs['graph']['outcome']} in {runs['graph']['sim_s']} s of sim time")
    print(f"{'us per sim step':34}{'offline':>10}{'graph':>10}")
    rows = [(label, 'us_per_step', label) for label in step_timers.TIMED]
    rows += [('the shared cores', 'shared_us_per_step', None),
             ('the rest (glue; messaging)', 'rest_us_per_step', None),
             ('wall time', 'wall_us_per_step', None)]
    for label, key, sub in rows:
        cells = [runs[n][key][sub] if sub else runs[n][key] for n in ('offline', 'graph')]
        print(f'{label:34}{cells[0]:>10.1f}{cells[1]:>10.1f}')
    for name in ('offline', 'graph'):
        gc_text = ', '.join(f"{g} {v['collections']} ({v['total_ms']} ms, max {v['max_ms']} ms)"
                            for g, v in runs[name]['gc'].items())
        print(f"{name}: {runs[name]['steps']} steps; collections {gc_text}; "
              f"{runs[name]['live_objects']} live objects at the end")
    ratio = runs['offline']['wall_us_per_step'] / runs['graph']['wall_us_per_step']
    print(f'graph steps/s against offline: {ratio:.2f}')
    print(json.dumps({'task': args.task, 'seed': args.seed, 'values': values,
                      'graph_to_offline_rate': round(ratio, 3), **runs}))


if __name__ == '__main__':
    main()
