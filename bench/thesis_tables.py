"""The thesis' result tables (4.1-4.4) through `campaign`: outcomes, times, physics cost.

Runs each named reproduction (its rows with the thesis' trial counts, seeds from 0, offline,
one worker per core) into a temporary folder, prints the campaign's table, then per row the
wall time of the row, the mean wall time per trial and the cost per step (wall time over
simulated steps: physics, sensor chain, controller and supervisor of one 1 ms step), and
each failed trial with its reason; last, one JSON line with the figures. --tables picks
some, --trials overrides the counts.
"""

import argparse
import json
import statistics
import sys
import tempfile
import time

from assembly_rigs import campaign


def row_costs(folder) -> dict:
    """Per row: trials, wall time per trial, cost per step (ms), summed wall time."""
    rows = {}
    for record in campaign.load_results(folder):
        result = record['result']
        entry = rows.setdefault(record['row'], {'walls': [], 'costs': []})
        if result.get('steps'):
            entry['walls'].append(result['wall_time_s'])
            entry['costs'].append(result['wall_time_s'] / result['steps'] * 1e3)
    return {label: {'trials': len(e['walls']),
                    'wall_per_trial_s': round(statistics.mean(e['walls']), 2),
                    'cost_per_step_ms': round(statistics.mean(e['costs']), 3),
                    'wall_sum_s': round(sum(e['walls']), 1)}
            for label, e in rows.items() if e['walls']}


def main(argv=None) -> None:
    """Run the tables and print them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--tables', nargs='*', default=['table4.1', 'table4.2', 'table4.3',
                                                        'table4.4'])
    parser.add_argument('--trials', type=int, help="instead of the thesis' counts")
    parser.add_argument('--workers', type=int)
    args = parser.parse_args(argv)
    figures = {}
    for name in args.tables:
        spec = campaign.thesis_spec(name, trials=args.trials)
        with tempfile.TemporaryDirectory(prefix=f'bench_{name}_') as folder:
            start = time.monotonic()
            campaign.run_campaign(spec, folder, workers=args.workers, progress=False)
            wall = time.monotonic() - start
            print(campaign.report(folder))
            records = campaign.load_results(folder)
            summary = campaign.summarise(spec, records)
            costs = row_costs(folder)
        failures = [{'row': r['row'], 'seed': r['seed'], 'reason': r['result'].get('reason')}
                    for r in records if not r['result'].get('success')]
        for failure in failures:
            print(f"failed: {failure['row']}, seed {failure['seed']}: {failure['reason']}")
        print(f"{'row':<24}{'trials':>7}{'wall/trial s':>14}{'ms/step':>9}{'row wall s':>12}")
        for label, cost in costs.items():
            print(f"{label:<24}{cost['trials']:>7}{cost['wall_per_trial_s']:>14.2f}"
                  f"{cost['cost_per_step_ms']:>9.3f}{cost['wall_sum_s']:>12.1f}")
        print(f'{name}: {wall:.0f} s of wall time for the table\n')
        figures[name] = {'wall_s': round(wall, 1), 'rows': {
            row['row']: dict(successes=row['successes'], trials=row['trials'],
                             mean_s=row['mean_s'], sd_s=row['sd_s'], max_s=row['max_s'],
                             peak_force_mean_n=row['peak_force_mean_n'],
                             **{k: v for k, v in costs.get(row['row'], {}).items()
                                if k != 'trials'}) for row in summary},
            'failures': failures}
    print(json.dumps(figures))
    sys.stdout.flush()


if __name__ == '__main__':
    main()
