"""Peg-in-maze verdicts (thesis 5.6): the supervisor against the oracle, offline, noise on.

For each configuration (all 48 unless --configurations or --every pick some) one trial per
seed (--seeds, default one seed per configuration, drawn from --seed-base): the outcome
against the oracle's verdict (assemble every solvable configuration, give up on every futile
one), the layer identifications against the true types, and the time of the thesis'
backtracking configuration C,SS+,C,DS,SS-,C over --thesis-seeds seeds (target <= 180 s of
sim time; the thesis: 6-7 minutes). Prints the confusion table, the identification accuracy,
per-trial rows, then one JSON line. --trials-file FILE appends each trial's result to FILE
as one JSON line the moment it ends (a bench stopped midway keeps what it ran); --tabulate
FILE prints the tables from such a file, running nothing.
"""

import argparse
from concurrent.futures import as_completed, ProcessPoolExecutor
import json
import os
import statistics
import sys
import time

THESIS_CASE = 'C,SS+,C,DS,SS-,C'


def trial(args) -> dict:
    """One offline trial: its result and the truth it is judged against."""
    from adept_sim.fixtures.peg_in_maze import oracle, parse_configuration
    from assembly_rigs.trial import run_offline
    configuration, seed = args
    truth = {str(i): str(layer.kind) for i, layer in
             enumerate(parse_configuration(configuration), start=1)}
    try:
        result, _ = run_offline('peg_in_maze', seed, {'configuration': configuration})
    except Exception as error:                  # noqa: B902 - one trial's failure, recorded
        return {'configuration': configuration, 'seed': seed,
                'solvable': oracle(configuration)['solvable'], 'outcome': 'error',
                'reason': f'{type(error).__name__}: {error}', 'time_s': None,
                'wall_s': None, 'figures': {}, 'truth': truth}
    return {'configuration': configuration, 'seed': seed,
            'solvable': oracle(configuration)['solvable'], 'outcome': result['outcome'],
            'reason': result['reason'], 'time_s': result['total_time_s'],
            'wall_s': result.get('wall_time_s'), 'figures': result['figures'],
            'truth': truth}


def main(argv=None) -> int:
    """Run the trials and print the tables."""
    from adept_sim.fixtures.peg_in_maze import all_configurations
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--configurations', nargs='*', help='instead of all 48')
    parser.add_argument('--every', type=int, default=1, help='every Nth of the 48')
    parser.add_argument('--seed-base', type=int, default=5000)
    parser.add_argument('--thesis-seeds', type=int, default=5)
    parser.add_argument('--workers', type=int, default=os.cpu_count() or 1)
    parser.add_argument('--trials-file', help="append each trial's result here (JSON lines)")
    parser.add_argument('--tabulate', metavar='FILE',
                        help='print the tables of a --trials-file; run nothing')
    args = parser.parse_args(argv)
    if args.tabulate:
        with open(args.tabulate, encoding='utf-8') as f:
            results = [json.loads(line) for line in f if line.strip()]
        return tabulate(results, None)
    configurations = args.configurations or all_configurations()[::args.every]
    jobs = [(c, args.seed_base + k) for k, c in enumerate(configurations)]
    jobs += [(THESIS_CASE, args.seed_base + 1000 + k) for k in range(args.thesis_seeds)]
    start = time.monotonic()
    from tqdm import tqdm
    results = [None] * len(jobs)
    with ProcessPoolExecutor(args.workers) as pool:
        futures = {pool.submit(trial, job): k for k, job in enumerate(jobs)}
        for future in tqdm(as_completed(futures), total=len(jobs), unit='trial',
                           file=sys.stderr, dynamic_ncols=True):
            k = futures[future]
            results[k] = dict(future.result(), thesis_case=k >= len(configurations))
            if args.trials_file:
                with open(args.trials_file, 'a', encoding='utf-8') as f:
                    f.write(json.dumps(results[k]) + '\n')
    return tabulate(results, time.monotonic() - start)


def tabulate(results: list, wall) -> int:
    """Print the per-trial rows, the confusion table and the figures (JSON last)."""
    verdicts = [r for r in results if not r['thesis_case']]
    thesis = [r for r in results if r['thesis_case']]
    print(f"{'configuration':<20}{'seed':>6}{'oracle':>10}{'outcome':>13}{'sim s':>8}"
          f"{'turns':>6}{'back':>5}{'probe':>6}  identified (true)")
    for r in results:
        f = r['figures']
        ids = ', '.join(f"{i['layer']}:{i['type']}({r['truth'][str(i['layer'])]})"
                        for i in f.get('identifications', []))
        sim_s = '-' if r['time_s'] is None else f"{r['time_s']:.1f}"
        print(f"{r['configuration']:<20}{r['seed']:>6}"
              f"{'solvable' if r['solvable'] else 'futile':>10}{r['outcome']:>13}"
              f"{sim_s:>8}{f.get('turns', 0):>6}{f.get('backtracks', 0):>5}"
              f"{f.get('probes', 0):>6}  {ids}")
        if r['reason']:
            print(f"{'':<26}{r['reason'][:110]}")
    confusion = {}
    for r in verdicts:
        key = ('solvable' if r['solvable'] else 'futile', r['outcome'])
        confusion[key] = confusion.get(key, 0) + 1
    outcomes = ('assembled', 'no_solution', 'failed', 'aborted', 'error')
    header = 'oracle \\ outcome'
    print(f'\n{header:<18}' + ''.join(f'{o:>13}' for o in outcomes))
    for truth in ('solvable', 'futile'):
        print(f'{truth:<18}' + ''.join(f'{confusion.get((truth, o), 0):>13}'
                                       for o in outcomes))
    right = sum(1 for r in verdicts if (r['outcome'] == 'assembled') == r['solvable']
                and r['outcome'] in ('assembled', 'no_solution'))
    identifications = [(i['type'], r['truth'][str(i['layer'])]) for r in results
                       for i in r['figures'].get('identifications', [])]
    correct = sum(1 for found, true in identifications if found == true)
    accuracy = correct / len(identifications) if identifications else float('nan')
    times = [r['time_s'] for r in thesis if r['outcome'] == 'assembled']
    mean = statistics.mean(times) if times else float('nan')
    every = [r['time_s'] for r in thesis if r['time_s'] is not None]
    mean_all = statistics.mean(every) if every else float('nan')
    print(f'\nverdicts right: {right}/{len(verdicts)}; identifications right: '
          f'{correct}/{len(identifications)} ({100 * accuracy:.1f}%, target >= 95%)')
    print(f'{THESIS_CASE}: {len(times)}/{len(thesis)} assembled, mean {mean:.1f} s of sim '
          f'time over those, {mean_all:.1f} s over all (target <= 180 s; thesis 360-420 s); '
          + ('' if wall is None else f'wall {wall:.0f} s for the bench'))
    figures = {'verdicts_right': right, 'verdicts': len(verdicts),
               'confusion': {f'{a}/{b}': n for (a, b), n in sorted(confusion.items())},
               'identifications_right': correct, 'identifications': len(identifications),
               'identification_accuracy': round(accuracy, 4) if identifications else None,
               'thesis_case_assembled': len(times), 'thesis_case_trials': len(thesis),
               'thesis_case_mean_s': round(mean, 1) if times else None,
               'thesis_case_mean_all_s': round(mean_all, 1) if every else None,
               'thesis_case_times_s': [r['time_s'] for r in thesis],
               'wall_s': None if wall is None else round(wall)}
    print(json.dumps(figures))
    sys.stdout.flush()
    return 0


if __name__ == '__main__':
    sys.exit(main())
