"""Free-space lockstep benchmark (joint control): steps/s and real-time factor of the graph.

Measures (1) pure physics + control in one Python loop (no ROS), (2) the graph's own cores in
one loop (no ROS: the world, the sensor chain and the controller cycle, as the offline trials
run them), (3) the graph as separate processes, (4) the graph with --single-process (lockstep
topics on the intra-process bus), (5) the same with --no-intra-process (on the middleware);
the messaging overhead per step is the graph time per step minus the pure time per step, and
what the graph adds, minus the cores' time per step. Prints a table, then one JSON line.
"""

import argparse
import json
import math
import sys
import time

import numpy as np

from adept_common.resources import share_file
from adept_common.robot import HOME_Q, RobotModel
from adept_nac.admittance import default_gains
from adept_nac.control import actuator_command, default_pd_gains, IdentifiedParams, JointPd
from adept_sim.plant import load_plant
from adept_sim.world import AdeptWorld
from assembly_rigs.closed_loop import ClosedLoop
from assembly_rigs.graph import lockstep_rate

PURE_STEPS = 20000


def pure_rate() -> float:
    """Physics + PD + motor corrections, no messaging."""
    world = AdeptWorld(share_file('urdf/adept_one.urdf'), load_plant(share_file(
        'config/plant.yaml')))
    model = RobotModel.from_file(share_file('urdf/adept_one.urdf'))
    ident = IdentifiedParams.load(share_file('config/identified.yaml'))
    pd = JointPd(default_pd_gains(), 1e-3)
    pd.set_target(np.array([0.3, math.pi / 2 - 0.5, -0.12, 1.0]))
    start = time.perf_counter()
    for _ in range(PURE_STEPS):
        state = world.arm_state()
        world.step(actuator_command(pd.update(state.position, state.velocity), model.coupling,
                                    ident))
    rate = PURE_STEPS / (time.perf_counter() - start)
    world.close()
    return rate


def cores_rate() -> float:
    """The graph's cores in one loop (ClosedLoop, joint PD holding its pose), no messaging."""
    loop = ClosedLoop(mode='pd', gains=default_gains(), q0=HOME_Q)
    loop.cycle.push_joint_target(loop.now_ns, np.array(HOME_Q))
    start = time.perf_counter()
    for _ in range(PURE_STEPS):
        loop.cycle_step()
    rate = PURE_STEPS / (time.perf_counter() - start)
    loop.close()
    return rate


def main(argv=None) -> None:
    """Run the measurements and print the table and the JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--only', choices=('separate', 'single'),
                        help='measure one graph configuration (plus the pure loop)')
    args = parser.parse_args(argv)
    pure = pure_rate()
    cores = cores_rate()
    # The foundation's figure: joint control (pd), as in the pure loop; NAC: nac_claims.py.
    pd = ['--params-file', str(share_file('config/joint_control.yaml'))]
    separate = lockstep_rate(pd) if args.only != 'single' else float('nan')
    single = lockstep_rate(pd + ['--single-process']) if args.only != 'separate' \
        else float('nan')
    # The same single process with the lockstep topics on the middleware (before the bus).
    single_dds = lockstep_rate(pd + ['--single-process', '--no-intra-process']) \
        if args.only != 'separate' else float('nan')
    rows = [('pure physics + control (no ROS)', pure, None),
            ("the graph's cores in one loop", cores, None),
            ('graph, separate processes', separate, 1500.0),
            ('graph, --single-process', single, 4000.0),
            ('  the same, --no-intra-process', single_dds, None)]
    print(f"{'configuration':<36}{'steps/s':>10}{'RTF':>8}{'target':>9}")
    rows = [row for row in rows if not math.isnan(row[1])]
    for name, rate, target in rows:
        print(f'{name:<36}{rate:>10.0f}{rate / 1000:>8.2f}'
              f"{'' if target is None else f'{target:>9.0f}'}")
    figures = {'pure_steps_per_s': round(pure), 'cores_steps_per_s': round(cores)}
    for name, rate in (('separate', separate), ('single', single), ('single_dds', single_dds)):
        if math.isnan(rate):
            continue
        overhead_ms = (1 / rate - 1 / pure) * 1e3
        added_ms = (1 / rate - 1 / cores) * 1e3
        print(f'messaging overhead per step, {name}: {overhead_ms:.3f} ms '
              f"(beyond the graph's cores: {added_ms:.3f} ms)")
        figures.update({f'{name}_steps_per_s': round(rate), f'{name}_rtf': round(rate / 1000, 3),
                        f'overhead_ms_{name}': round(overhead_ms, 3),
                        f'added_ms_{name}': round(added_ms, 3)})
    print(json.dumps(figures))
    sys.stdout.flush()


if __name__ == '__main__':
    main()
