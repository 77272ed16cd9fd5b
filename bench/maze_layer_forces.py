"""What pushes a layer of the peg-in-maze while the supervisor searches on it (a diagnostic).

One seeded offline trial; every step, the contact forces on one layer's body summed by what
touches it (the peg's body, its key, the layer above, the layer below, the container), and
the layer's hole centre. Per window (--window-s) the mean force of each and how far the
hole moved; a window's drift is put down to the key when the key pushed sideways by more
than KEY_PUSH_N; else, when the peg's sideways force was at least FRICTION_SHARE of
Coulomb's limit on its press, to the peg's edge if at least EDGE_SHARE of that force came
from the contact normals (the peg's rim tipped onto, or lodged against, the hole's rim),
else to the peg's friction; else to the rest. Prints the windows in which
the hole moved most, a table of drift per cause, then one JSON line. Not part of `make
bench`: it explains a figure of bench/maze_verdicts.py, it is not one.
"""

import argparse
import json
import math
import sys

import numpy as np
import pybullet as pb

from adept_sim.fixtures.layers import hole_positions, LAYER_FRICTION, LAYER_THICKNESS_M
from adept_sim.fixtures.peg_in_maze import KEYED_PEG, PEG_RADIUS_M
from assembly_rigs.trial import run_offline

KEY_PUSH_N = 3.0
FRICTION_SHARE = 0.8
MU = KEYED_PEG.friction * LAYER_FRICTION        # Bullet multiplies the two frictions
KEY_FROM_AXIS_M = PEG_RADIUS_M + 0.0005
TIP_BELOW_FRAME_M = -KEYED_PEG.bottom_m()       # the key is flush with the peg's bottom
ON_LAYER_M = 0.001               # the tip within this below the layer's top: pressing on it
SOURCES = ('peg', 'key', 'above', 'below', 'container')
EDGE_SHARE = 0.5          # the peg's normal forces' sideways part over its sideways force


class LayerForces:
    """The observer of run_offline: sums the contact forces on one layer per window."""

    def __init__(self, layer: int, window_s: float, until_s: float) -> None:
        self.layer, self.window_s, self.until_s = layer, window_s, until_s
        self.windows = []
        self.inside_s = 0.0          # time with the tip below the layer's top: not counted
        self.first_hole = self.last_hole = self.counted_hole = None
        self._open = None

    def __call__(self, loop, fixture, core) -> None:
        """Add this step's contact forces on the layer to the current window."""
        world, t = loop.world, loop.world.time_s
        if t > self.until_s:
            return
        c = world.client
        body = fixture.layers[self.layer - 1]
        names = {b: ('above' if i < self.layer else 'below')
                 for i, b in enumerate(fixture.layers, start=1) if b != body}
        hole = hole_positions(fixture, c)[self.layer - 1]
        self.last_hole = hole
        # The part frame's z axis is the peg's axis.
        tcp = pb.getLinkState(world.robot, world.part_link, physicsClientId=c)[4]
        top = fixture.layer_poses(c)[self.layer - 1][2] + LAYER_THICKNESS_M / 2
        if tcp[2] - TIP_BELOW_FRAME_M < top - ON_LAYER_M:
            self._close(hole)                  # the peg is in the layer's hole, or deeper
            self._open = None
            self.inside_s += world.dt_s
            return
        if self.first_hole is None:
            self.first_hole = hole.copy()
        if self._open is None or t >= self._open['t0'] + self.window_s - 1e-9:
            self._close(hole)
            self._open = {'t0': t, 'hole0': hole.copy(), 'n': 0, 'state': core.state_name,
                          'sum': {k: np.zeros(3) for k in SOURCES},
                          'peg_normal': np.zeros(3)}
        w = self._open
        w['n'] += 1
        for cp in pb.getContactPoints(bodyA=body, physicsClientId=c):
            other = cp[2]
            if other == world.robot:
                radial = math.hypot(cp[6][0] - tcp[0], cp[6][1] - tcp[1])
                source = 'key' if radial > KEY_FROM_AXIS_M else 'peg'
            else:
                source = names.get(other, 'container')
            normal = np.array(cp[7]) * cp[9]                # on the layer (body A)
            force = normal + np.array(cp[10]) * cp[11] + np.array(cp[12]) * cp[13]
            w['sum'][source] += force
            if source == 'peg':
                w['peg_normal'] += normal

    def _close(self, hole) -> None:
        w = self._open
        if w is None or not w['n']:
            return
        mean = {k: v / w['n'] for k, v in w['sum'].items()}
        drift = float(np.hypot(*(hole - w['hole0'])))
        peg_side, peg_press = math.hypot(*mean['peg'][:2]), -mean['peg'][2]
        edge = math.hypot(*w['peg_normal'][:2]) / w['n']
        if math.hypot(*mean['key'][:2]) > KEY_PUSH_N:
            cause = 'key'
        elif peg_press > 1.0 and peg_side >= FRICTION_SHARE * MU * peg_press:
            cause = 'peg edge' if edge >= EDGE_SHARE * peg_side else 'peg friction'
        else:
            cause = 'other'
        below = mean['below']
        self.counted_hole = hole.copy()         # where the counted windows left it
        self.windows.append({'t': round(w['t0'], 3), 'state': w['state'],
                             'drift_mm': drift * 1e3, 'cause': cause, 'mean': mean,
                             'edge_n': edge,
                             'hole': hole.copy(),
                             'holding': math.hypot(*below[:2]) / max(below[2], 1e-9)})

    def finish(self) -> None:
        """Close the last window."""
        if self._open is not None:
            self._close(self.last_hole)
        self._open = None


def main(argv=None) -> int:
    """Run the trial, print the tables and the JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, default=5033)
    parser.add_argument('--configuration', default='C,SS+,DS,C,SS-,C')
    parser.add_argument('--layer', type=int, default=2, choices=range(2, 6))
    parser.add_argument('--until-s', type=float, default=40.0, help='sim time observed')
    parser.add_argument('--window-s', type=float, default=0.1)
    parser.add_argument('--top', type=int, default=12, help='windows listed')
    parser.add_argument('--param', action='append', default=[], metavar='NAME=VALUE',
                        help='a peg_in_maze parameter (repeatable), e.g. search_force_n=10')
    args = parser.parse_args(argv)
    values = {'configuration': args.configuration}
    for item in args.param:
        name, _, value = item.partition('=')
        values[name] = float(value)
    observer = LayerForces(args.layer, args.window_s, args.until_s)
    result, _ = run_offline('peg_in_maze', args.seed, values, max_time_s=args.until_s,
                            observe=observer)
    observer.finish()
    windows = observer.windows
    print(f'peg_in_maze seed {args.seed} {args.configuration}: layer {args.layer}, '
          f'{args.until_s:g} s of sim time, outcome {result["outcome"]} '
          f'({result.get("reason", "")})')
    print(f"{'t s':>8} {'state':<30}{'drift mm':>9}  {'cause':<13}{'edge N':>7}"
          + ''.join(f'{k + " x,y,z N":>22}' for k in ('peg', 'key', 'above', 'below')))
    for w in sorted(windows, key=lambda w: -w['drift_mm'])[:args.top]:
        cells = ''.join(f"{'%.1f,%.1f,%.1f' % tuple(w['mean'][k]):>22}"
                        for k in ('peg', 'key', 'above', 'below'))
        print(f"{w['t']:>8.2f} {w['state']:<30}{w['drift_mm']:>9.2f}  {w['cause']:<13}"
              f"{w['edge_n']:>7.1f}{cells}")
    by_cause = {}
    for w in windows:
        by_cause[w['cause']] = by_cause.get(w['cause'], 0.0) + w['drift_mm']
    path = sum(w['drift_mm'] for w in windows)
    net = (float(np.hypot(*(observer.counted_hole - observer.first_hole))) * 1e3
           if windows else 0.0)
    pressing = [w for w in windows if -w['mean']['peg'][2] > 1.0]
    ratio = (float(np.median([math.hypot(*w['mean']['peg'][:2]) / -w['mean']['peg'][2]
                              for w in pressing])) if pressing else float('nan'))
    holding = max((w['holding'] for w in windows), default=float('nan'))
    print(f"\n{'cause':<14}{'drift mm':>10}{'share':>8}")
    for cause, mm in sorted(by_cause.items(), key=lambda kv: -kv[1]):
        print(f'{cause:<14}{mm:>10.1f}{mm / path if path else 0:>8.0%}')
    print(f"the tip was below the layer's top for {observer.inside_s:.1f} s (not counted)")
    print(f"hole moved {net:.1f} mm net ({path:.1f} mm of path); the peg's sideways force "
          f'over its press, median {ratio:.2f} (mu {MU:.2f}); the layer below held at most '
          f'{holding:.2f} of its press')
    print(json.dumps({'seed': args.seed, 'configuration': args.configuration,
                      'layer': args.layer, 'until_s': args.until_s,
                      'outcome': result['outcome'], 'net_drift_mm': round(net, 2),
                      'path_mm': round(path, 2), 'inside_s': round(observer.inside_s, 2),
                      'drift_by_cause_mm': {k: round(v, 2) for k, v in by_cause.items()},
                      'peg_side_over_press': round(ratio, 3), 'mu': round(MU, 3),
                      'holding_max': round(holding, 3)}))
    sys.stdout.flush()
    return 0


if __name__ == '__main__':
    sys.exit(main())
