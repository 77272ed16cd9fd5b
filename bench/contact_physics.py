"""Physics cost per step of the contact scenes: Bullet's default against the part's threshold.

Seeded offline trials of the holed layers, the forward clutch and the sun gear, each run with
the part's contacts all in the solver (Bullet's default contact processing threshold) and
with adept_sim.world.PART_CONTACT_PROCESSING_M, in turn (A B A B ...), so that the machine's
drift falls on both. Physics is the time in stepSimulation per step; the outcome, the sim
time and a digest of the result and of the trace (pose, wrench, state every 100 steps) tell
whether the threshold changed the trial. Prints a table, then one JSON line.
"""

import argparse
import hashlib
import json
import statistics
import sys
import time

import numpy as np

import adept_sim.world as world_module
from assembly_rigs.trial import run_offline

# Bullet's own default: every contact point in the manifold is processed.
BULLET_DEFAULT_M = 1e30
TRIALS = (
    ('peg_in_hole', 8, {'layers': 2}),
    ('peg_in_hole', 0, {'layers': 6, 'strategy': 'improved'}),
    ('peg_in_hole', 1, {'layers': 6}),
    ('forward_clutch', 0, {}),
    ('forward_clutch', 1, {'strategy': 'basic'}),
    ('sun_gear', 0, {}),
    ('sun_gear', 1, {'controller': 'ifc'}),
)


def digest(result: dict, trace) -> str:
    """SHA-1 of a trial's result (wall time left out) and trace: equal only if both are."""
    result = {k: v for k, v in result.items() if k != 'wall_time_s'}
    sha = hashlib.sha1(json.dumps(result, sort_keys=True).encode())
    for samples in (trace.t, trace.pose, trace.wrench):
        sha.update(np.asarray(samples, float).tobytes())
    sha.update(repr(trace.state).encode())
    return sha.hexdigest()


def timed_trial(task: str, seed: int, values: dict, threshold_m: float,
                max_time_s: float) -> dict:
    """Run one trial with this threshold; physics ms per step, outcome, digest."""
    real_step = world_module.pb.stepSimulation
    spent = [0.0, 0]

    def step(**kwargs):
        start = time.perf_counter()
        real_step(**kwargs)
        spent[0] += time.perf_counter() - start
        spent[1] += 1

    world_module.PART_CONTACT_PROCESSING_M = threshold_m
    world_module.pb.stepSimulation = step
    try:
        result, trace = run_offline(task, seed, values, trace_every=100, max_time_s=max_time_s)
    finally:
        world_module.pb.stepSimulation = real_step
    return {'outcome': result['outcome'], 'sim_s': result['total_time_s'],
            'physics_ms': 1e3 * spent[0] / max(spent[1], 1), 'digest': digest(result, trace)}


def main(argv=None) -> None:
    """Run every trial in both settings and print the table and the JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=2, help='runs of each setting')
    parser.add_argument('--max-time-s', type=float, default=60.0, help='sim time cap')
    args = parser.parse_args(argv)
    ours_m = world_module.PART_CONTACT_PROCESSING_M
    rows = []
    for task, seed, values in TRIALS:
        runs = {'default': [], 'ours': []}
        for _ in range(args.repeats):
            for name, threshold in (('default', BULLET_DEFAULT_M), ('ours', ours_m)):
                runs[name].append(timed_trial(task, seed, values, threshold, args.max_time_s))
        default = statistics.median(r['physics_ms'] for r in runs['default'])
        ours = statistics.median(r['physics_ms'] for r in runs['ours'])
        digests = {r['digest'] for r in runs['default'] + runs['ours']}
        trial = f'{task} {seed} {json.dumps(values, sort_keys=True)}'
        rows.append({'trial': trial,
                     'outcome': runs['ours'][0]['outcome'], 'sim_s': runs['ours'][0]['sim_s'],
                     'default_outcome': runs['default'][0]['outcome'],
                     'default_sim_s': runs['default'][0]['sim_s'],
                     'physics_ms_default': round(default, 3), 'physics_ms': round(ours, 3),
                     'ratio': round(ours / default, 3), 'identical': len(digests) == 1})
        sys.stdout.flush()
    print(f"{'trial':<56}{'outcome':>11}{'sim s':>8}{'default':>9}{'default ms':>12}"
          f"{'ours ms':>9}{'ratio':>7}{'same':>6}")
    for r in rows:
        print(f"{r['trial']:<56}{r['outcome']:>11}{r['sim_s']:>8.2f}{r['default_sim_s']:>9.2f}"
              f"{r['physics_ms_default']:>12.3f}{r['physics_ms']:>9.3f}{r['ratio']:>7.2f}"
              f"{'yes' if r['identical'] else 'NO':>6}")
    ratios = [r['ratio'] for r in rows]
    print(f'physics per step, ours / Bullet default: median {statistics.median(ratios):.2f} '
          f'(target 0.5); trials unchanged: {sum(r["identical"] for r in rows)}/{len(rows)}')
    print(json.dumps({'threshold_m': ours_m, 'repeats': args.repeats,
                      'median_ratio': statistics.median(ratios),
                      'identical': sum(r['identical'] for r in rows), 'trials': rows}))


if __name__ == '__main__':
    main()
