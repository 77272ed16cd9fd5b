"""Multi-tier peg-in-hole over seeded trials: the thesis' experiment and the improved strategy.

Thesis (5.5.4): ten trials, mean 140 s per assembly, ~60 s of it boundary location, ~20 s to
find a hole at maximum eccentricity. Rows (--rows strategy:controller,...): the thesis
strategy under ifc (as the thesis ran it, eq. 5.1) and under nac, the improved strategy
under nac. Targets: every row 10/10; the thesis rows' mean <= 140 s of sim time, the
improved row's <= 60 s. --case corner runs the named corner-hole case (layer 2 in a
corner, its hole at maximum eccentricity: the thesis found it in ~20 s).

Each trial is one six-layer task drawn from its seed (0..N-1), run to its outcome with the
supervisor's core on the closed loop without messaging (assembly_rigs.trial: world, JR3
chain with seeded noise, the controller cycle, the node's command lead), two at a time.
--graph runs them through the real node graph instead (one at a time, slower; with
--single-process, bringup's single process), each after the same trial offline: the
steps per wall second of both (graph: the assembly's sim steps from the start's answer to the
result, its configuring included; offline: the trial's loop) and their ratio (issue target:
the graph at >= 80% of the offline loop). A graph trial is not the offline trial of its seed
(its assembly starts after the graph has run a while, on the step the start lands on).
Prints a table per trial and a summary, then one JSON line with the figures.
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import json
import math
import statistics
import sys

from adept_sim.fixtures.peg_in_hole import CASES, peg_in_hole_task
from assembly_supervisor.assemblies.peg_in_hole import STRATEGIES
from assembly_supervisor.spec import CONTROLLERS


def trial(args: tuple) -> dict:
    """Run one trial; args: seed, strategy:controller, layers, graph, case, single process."""
    seed, row, layers, graph, case, single_process = args
    strategy, controller = row.split(':')
    task = peg_in_hole_task(seed, layers=layers, case=case)
    values = {'strategy': strategy, 'controller': controller, 'layers': layers, 'case': case}
    from assembly_rigs.trial import run_offline
    offline, _ = run_offline('peg_in_hole', seed, values)
    offline_rate = steps_per_s(offline['end_time_s'], offline['wall_time_s'])
    if graph:
        import time
        from assembly_rigs import demo
        start = time.monotonic()
        result = demo.run('peg_in_hole', seed=seed, values=values,
                          single_process=single_process) or {
            'outcome': 'no result', 'success': False, 'total_time_s': float('nan'),
            'figures': {}}
        result['wall_time_s'] = round(time.monotonic() - start, 1)
        result['steps_per_s'] = steps_per_s(result['total_time_s'],
                                            result.get('assembly_wall_s', float('nan')))
        result['offline_steps_per_s'] = offline_rate
    else:
        result = offline
        result['steps_per_s'] = offline_rate
    eccentricities = task.eccentricities()
    worst = max(range(task.layers), key=lambda i: eccentricities[i])
    per_layer = result.get('figures', {}).get('search_time_per_layer_s', {})
    result['max_eccentricity_mm'] = round(eccentricities[worst] * 1e3, 1)
    result['search_at_max_eccentricity_s'] = per_layer.get(str(worst + 1), 0.0)
    result['holes_mm'] = [round(d * 1e3) for d in task.hole_diameters]
    result['layer2_search_s'] = per_layer.get('2', 0.0)
    return result


def steps_per_s(sim_s: float, wall_s: float) -> float:
    """1 ms sim steps per wall second (nan without a wall time)."""
    return round(1e3 * sim_s / wall_s, 1) if wall_s > 0.0 else float('nan')


def median_or_none(values) -> float:
    """The median of the finite values (a graph trial without a result has none), or None."""
    finite = [v for v in values if math.isfinite(v)]
    return round(statistics.median(finite), 3) if finite else None


def summarise(results: list) -> dict:
    """Successes, mean, sd, max of the sim time; mean boundary location and wall time."""
    times = [r['total_time_s'] for r in results if r['success']]
    return {'trials': len(results), 'successes': sum(r['success'] for r in results),
            'mean_s': round(statistics.mean(times), 1) if times else None,
            'sd_s': round(statistics.stdev(times), 1) if len(times) > 1 else 0.0,
            'max_s': round(max(times), 1) if times else None,
            'boundary_location_mean_s': round(statistics.mean(
                r['figures'].get('boundary_location_s', 0.0) for r in results), 1),
            'false_events_recovered': sum(r['figures'].get('false_events_recovered', 0)
                                          for r in results),
            'search_per_layer_mean_s': {str(k): round(statistics.mean(
                r['figures'].get('search_time_per_layer_s', {}).get(str(k), 0.0)
                for r in results), 1) for k in range(1, 7)},
            'layer2_search_mean_s': round(statistics.mean(r['layer2_search_s']
                                                          for r in results), 1),
            'outcomes': {o: sum(r['outcome'] == o for r in results)
                         for o in sorted({r['outcome'] for r in results})},
            'wall_per_trial_s': round(statistics.mean(r['wall_time_s'] for r in results), 1),
            'steps_per_s_median': median_or_none(r['steps_per_s'] for r in results)}


def main(argv=None) -> None:
    """Run the benchmark."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--trials', type=int, default=10)
    parser.add_argument('--layers', type=int, default=6)
    parser.add_argument('--rows', default='thesis:ifc,thesis:nac,improved:nac',
                        help='strategy:controller pairs, comma-separated')
    parser.add_argument('--case', default='', choices=CASES)
    parser.add_argument('--graph', action='store_true', help='through the real node graph')
    parser.add_argument('--single-process', action='store_true',
                        help="with --graph: bringup's single process")
    parser.add_argument('--workers', type=int, default=2)
    args = parser.parse_args(argv)
    strategies = args.rows.split(',')
    for row in strategies:
        strategy, _, controller = row.partition(':')
        if strategy not in STRATEGIES or controller not in CONTROLLERS:
            parser.error(f'row {row!r}: strategy:controller, strategy one of '
                         f"{', '.join(STRATEGIES)}, controller one of {', '.join(CONTROLLERS)}")
    if args.single_process and not args.graph:
        parser.error('--single-process needs --graph')
    jobs = [(seed, s, args.layers, args.graph, args.case, args.single_process)
            for s in strategies
            for seed in range(args.trials)]
    if args.graph or args.workers == 1:
        results = [trial(job) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            results = list(pool.map(trial, jobs))
    print(f"{'row':<14}{'seed':>5}  {'holes mm':<26}{'ecc mm':>7}{'outcome':>12}"
          f"{'sim s':>8}{'BL s':>7}{'ecc s':>7}{'L2 s':>7}{'false':>6}{'wall s':>8}"
          f"{'steps/s':>9}" + (f"{'offline':>9}{'ratio':>7}" if args.graph else ''))
    for job, r in zip(jobs, results):
        f = r.get('figures', {})
        print(f"{job[1]:<14}{job[0]:>5}  {str(r['holes_mm']):<26}"
              f"{r['max_eccentricity_mm']:>7.1f}{r['outcome']:>12}{r['total_time_s']:>8.1f}"
              f"{f.get('boundary_location_s', 0.0):>7.1f}"
              f"{r['search_at_max_eccentricity_s']:>7.1f}{r['layer2_search_s']:>7.1f}"
              f"{f.get('false_events_recovered', 0):>6}{r['wall_time_s']:>8.1f}"
              f"{r['steps_per_s']:>9.0f}" + (
                  f"{r['offline_steps_per_s']:>9.0f}"
                  f"{r['steps_per_s'] / r['offline_steps_per_s']:>7.2f}" if args.graph else ''))
    figures = {'mode': ('graph single process' if args.single_process else 'graph')
               if args.graph else 'offline', 'layers': args.layers, 'case': args.case}
    if args.graph:
        ratios = [r['steps_per_s'] / r['offline_steps_per_s'] for r in results
                  if math.isfinite(r['steps_per_s'])]
        figures['graph_to_offline_rate'] = {
            'median': median_or_none(ratios),
            'min': round(min(ratios), 3) if ratios else None,
            'max': round(max(ratios), 3) if ratios else None, 'target': 0.8}
    targets = {'thesis': 140.0, 'improved': 60.0}
    print()
    print(f"{'row':<14}{'ok':>7}{'mean s':>8}{'sd s':>7}{'max s':>7}{'BL s':>7}{'L2 s':>7}"
          f"{'target':>14}{'met':>5}  per layer (s)")
    for strategy in strategies:
        summary = summarise([r for job, r in zip(jobs, results) if job[1] == strategy])
        target = targets[strategy.split(':')[0]]
        summary['met'] = bool(summary['successes'] == summary['trials']
                              and summary['mean_s'] is not None
                              and summary['mean_s'] <= target)
        figures[strategy] = summary
        per_layer = ' '.join(f'{v:.0f}' for v in summary['search_per_layer_mean_s'].values())
        print(f"{strategy:<14}{summary['successes']:>4}/{summary['trials']:<2}"
              f"{summary['mean_s'] or float('nan'):>8.1f}{summary['sd_s']:>7.1f}"
              f"{summary['max_s'] or float('nan'):>7.1f}"
              f"{summary['boundary_location_mean_s']:>7.1f}"
              f"{summary['layer2_search_mean_s']:>7.1f}"
              f"{'all, <= ' + str(int(target)) + ' s':>14}"
              f"{'yes' if summary['met'] else 'NO':>5}  {per_layer}")
    rate = figures.get('graph_to_offline_rate')
    if rate and rate['median'] is not None:
        print(f"\n{figures['mode']} steps/s against the offline loop's, per trial: median "
              f"{rate['median']:.2f} ({rate['min']:.2f}-{rate['max']:.2f}), target 0.80: "
              f"{'met' if rate['median'] >= 0.8 else 'NOT met'}")
    print(json.dumps(figures))
    sys.stdout.flush()


if __name__ == '__main__':
    main()
