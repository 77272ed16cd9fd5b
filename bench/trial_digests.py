"""Digests of seeded offline trials: does a change leave every result the same, to the bit?

A diagnostic, not in `make bench` (README "Benchmark"). Each trial runs offline to its
outcome (or the sim time cap) and is digested: its result (without the wall time) and its
trace (time, TCP pose, wrench every 100 steps, and the automaton's state). Run it on the
tree before a change with `--save FILE`, then on the changed tree with `--against FILE`:
the table says, per trial, whether the digest is the same; the exit status is 1 when one is
not. Prints a table, then one JSON line (trial -> digest).
"""

import argparse
import json
from pathlib import Path
import sys
import time

import contact_physics      # bench/ is the script's folder: on sys.path
from contact_physics import digest

from assembly_rigs.trial import run_offline

# The contact scenes of bench/contact_physics.py, both controllers, the original NAC, and
# two peg-in-maze configurations: every core runs in at least one of them.
TRIALS = contact_physics.TRIALS + (
    ('peg_in_hole', 3, {'layers': 2, 'controller': 'ifc'}),
    ('forward_clutch', 2, {'controller': 'ifc'}),
    ('peg_in_hole', 4, {'layers': 6, 'strategy': 'improved', 'controller': 'nac_original'}),
    ('peg_in_maze', 5001, {}),
    ('peg_in_maze', 7014, {}),
)
TRACE_EVERY = 100


def trial_key(task: str, seed: int, values: dict) -> str:
    """How a trial is named in the table and the JSON line."""
    return f'{task} {seed} {json.dumps(values, sort_keys=True)}'


def saved_digests(path: Path) -> dict:
    """Read the JSON line (the last line that is one) of an earlier run's output."""
    lines = [line for line in Path(path).read_text().splitlines() if line.startswith('{')]
    if not lines:
        raise SystemExit(f'{path}: no JSON line of trial_digests.py in it')
    return json.loads(lines[-1])


def main(argv=None) -> int:
    """Run the trials; compare with --against; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--max-time-s', type=float, default=40.0, help='sim time cap')
    parser.add_argument('--trials', type=int, default=len(TRIALS),
                        help='run the first N trials only')
    parser.add_argument('--save', type=Path, help='also write the JSON line to this file')
    parser.add_argument('--against', type=Path,
                        help="an earlier run's output (or --save file) to compare with")
    args = parser.parse_args(argv)
    if not 1 <= args.trials <= len(TRIALS):
        parser.error(f'--trials must be in 1..{len(TRIALS)}')
    if not args.max_time_s > 0.0:
        parser.error('--max-time-s must be positive')
    before = saved_digests(args.against) if args.against else None
    digests, rows = {}, []
    for task, seed, values in TRIALS[:args.trials]:
        start = time.perf_counter()
        result, trace = run_offline(task, seed, values, trace_every=TRACE_EVERY,
                                    max_time_s=args.max_time_s)
        key = trial_key(task, seed, values)
        digests[key] = digest(result, trace)
        same = '' if before is None else ('-' if key not in before
                                          else 'yes' if before[key] == digests[key] else 'NO')
        rows.append((key, result['outcome'], result['total_time_s'],
                     time.perf_counter() - start, digests[key][:12], same))
        print(f'{key}: {result["outcome"]}', file=sys.stderr, flush=True)
    print(f"{'trial':<70}{'outcome':>11}{'sim s':>8}{'wall s':>8}  {'digest':<13}"
          + ('same' if before is not None else ''))
    for key, outcome, sim_s, wall_s, short, same in rows:
        print(f'{key:<70}{outcome:>11}{sim_s:>8.2f}{wall_s:>8.1f}  {short:<13}{same}')
    changed = [row[0] for row in rows if row[5] == 'NO']
    if before is not None:
        print(f'same as {args.against}: {sum(row[5] == "yes" for row in rows)}/{len(rows)}'
              + (f'; changed: {", ".join(changed)}' if changed else ''))
    line = json.dumps(digests)
    if args.save:
        args.save.write_text(line + '\n')
    print(line)
    return 1 if changed else 0


if __name__ == '__main__':
    sys.exit(main())
