"""Robot identification (thesis ch. 3) through the graph: accuracy, wall time, NAC with it.

Starts bringup in its own ROS domain, runs `identify all` against it (ROS only, sensor noise
on), and compares what it wrote with the plant's ground truth (config/plant.yaml and the
multibody's inertias): Coulomb friction within 10%, gravity within 5%, inertias within 10%,
dead bands within 0.3 N m, the J3 gain within 5% (and J2's wind-up and J4's viscous
coefficient within 25%, motor 3's amplifier offset within 0.5 N: figures of this
repository, not the issue's), all four joints in under 10 minutes of wall time. Then NAC
claims 1 and 2 (bench/nac_claims.py) with the identified file against the same claims with
the true values (config/identified.yaml: the thesis' values, which the plant is built
from): within 20%. `--offline` runs the experiments on the closed loop
instead. Prints the table, then one JSON line.
"""

import argparse
import json
import math
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np
import yaml

from adept_common.resources import share_file
from adept_nac import identification as ic
from adept_sim.plant import load_plant
from adept_sim.world import AdeptWorld, identification_truth
from assembly_rigs import claims
from assembly_rigs.graph import GraphProcess, isolated_domain_id, isolated_env

WALL_TARGET_S = 600.0


def run_identify(folder: Path, *, offline: bool) -> float:
    """Run `identify all` into folder; return its wall time."""
    command = [sys.executable, '-m', 'assembly_rigs.identify', 'all', '--output',
               str(folder / 'identified.yaml'), '--plots', str(folder / 'plots')]
    start = time.monotonic()
    if offline:
        subprocess.run(command + ['--offline', '--seed', '9071'], check=True)
        return time.monotonic() - start
    domain = isolated_domain_id()
    with GraphProcess(domain_id=domain, log_path=str(folder / 'graph.log')):
        time.sleep(5.0)               # identify waits for the graph itself; this only
        start = time.monotonic()      # keeps bringup's start-up out of its wall time
        subprocess.run(command, env=isolated_env(domain), check=True)
        return time.monotonic() - start


def main(argv=None) -> None:
    """Identify, compare, print the table and the JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--offline', action='store_true')
    args = parser.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix='fga_identify_'))
    wall_s = run_identify(folder, offline=args.offline)
    written = yaml.safe_load((folder / 'identified.yaml').read_text())
    report = json.loads((folder / 'identified.json').read_text())
    world = AdeptWorld(share_file('urdf/adept_one.urdf'),
                       load_plant(share_file('config/plant.yaml')))
    try:
        truth = identification_truth(world, np.array(ic.START_Q))
    finally:
        world.close()
    rows = []

    def row(name, found, true, ok_text, ok):
        rows.append((name, found, true, ok_text, bool(ok)))

    def within(name, found, true, share):
        row(name, found, true, f'within {share:.0%}', abs(found / true - 1) <= share)
    for a, actuator in enumerate(ic.ACTUATORS):
        within(f'{actuator} Coulomb friction', report['friction'][actuator]['coulomb'],
               truth['coulomb'][a], 0.10)
    for a in (2, 3):
        actuator = ic.ACTUATORS[a]
        for source, found in (('power off', report['motors'][actuator]['gravity']),
                              ('sweeps', report['friction'][actuator]['load'])):
            within(f'{actuator} gravity ({source})', found, truth['gravity'][a], 0.05)
    for a, actuator in enumerate(ic.ACTUATORS):
        within(f'{actuator} inertia', report['inertia'][actuator]['inertia'],
               truth['inertia'][a], 0.10)
    for a in (0, 1):
        actuator = ic.ACTUATORS[a]
        found = report['motors'][actuator]['dead_band']
        row(f'{actuator} dead band', found, truth['dead_band'][a], 'within 0.3 N m',
            abs(found - truth['dead_band'][a]) <= 0.3)
    within('motor2 wind-up (N m/rad)', report['friction']['motor2']['position_slope'],
           truth['windup_j2'], 0.25)
    within('motor3 gain (1 / scale)', report['motors']['motor3']['gain'], truth['gain3'], 0.05)
    found = report['motors']['motor3']['offset']
    row('motor3 amplifier offset (N)', found, truth['output_offset'][2], 'within 0.5 N',
        abs(found - truth['output_offset'][2]) <= 0.5)
    within('motor4 viscous (N m s/rad)', report['friction']['motor4']['viscous'],
           truth['viscous'][3], 0.25)
    row('wall time, all four joints (s)', wall_s, WALL_TARGET_S, 'under 600 s',
        wall_s < WALL_TARGET_S)
    # NAC claims 1 and 2 with the identified values against the true ones.
    identified = folder / 'identified.yaml'
    settle = {k: claims.settling(mode='nac', identified_file=f)['robot_error_m'] * 1e3
              for k, f in (('true', None), ('identified', identified))}
    push = {k: claims.breakaway_force(mode='nac', identified_file=f)
            for k, f in (('true', None), ('identified', identified))}
    within('NAC claim 1: settling error (mm)', settle['identified'], settle['true'], 0.20)
    row('NAC claim 2: push to move 0.5 mm (N)', push['identified'], push['true'],
        'within 20%', math.isfinite(push['identified'])
        and abs(push['identified'] / push['true'] - 1) <= 0.20)
    print(f"{'figure':<38}{'identified':>12}{'truth':>12}  {'target':<26}result")
    for name, found, true, ok_text, ok in rows:
        print(f"{name:<38}{found:>12.5g}{true:>12.5g}  {ok_text:<26}{'pass' if ok else 'FAIL'}")
    print(f"written: {folder / 'identified.yaml'}; plots in {folder / 'plots'}")
    print(json.dumps({
        'passed': sum(r[4] for r in rows), 'figures': len(rows), 'wall_time_s': round(wall_s, 1),
        'sim_time_s': report['sim_time_s'],
        'coulomb': [round(report['friction'][a]['coulomb'], 4) for a in ic.ACTUATORS],
        'inertia': [round(report['inertia'][a]['inertia'], 5) for a in ic.ACTUATORS],
        'gravity_power_off': [round(report['motors'][a]['gravity'], 3) for a in ic.ACTUATORS],
        'dead_band': [round(report['motors'][a]['dead_band'], 3) for a in ic.ACTUATORS[:2]],
        'motor3_gain': round(report['motors']['motor3']['gain'], 4),
        'motor3_offset_n': round(report['motors']['motor3']['offset'], 3),
        'motor4_viscous': round(report['friction']['motor4']['viscous'], 4),
        'gravity_sweeps': [round(report['friction'][a]['load'], 3) for a in ic.ACTUATORS],
        'motor2_windup_nm_per_rad': round(report['friction']['motor2']['position_slope'], 4),
        'claim1_settling_mm': {k: round(v, 4) for k, v in settle.items()},
        'claim2_push_n': {k: round(v, 3) for k, v in push.items()},
        'written': written}))


if __name__ == '__main__':
    main()
