"""identify: the thesis' identification experiments (ch. 3) against the running graph.

`identify all | friction | inertia [--joint N] [--output FILE]` drives the controller's raw
mode through ROS only (its parameters, /nac/joint_target; it reads /joint_states and the
commands on /joint_commands; never config/plant.yaml), runs the experiments of
adept_nac.identification, and writes the identified values into FILE (default
./identified.yaml, config/identified.yaml's schema, atomically: the old file is untouched on
failure), a JSON report and PNG plots (thesis Figs. 3.6-3.14: friction against speed, the
sine fits). `--offline` runs the same experiments on the closed loop without ROS.
"""

import argparse
from dataclasses import replace
import json
import os
from pathlib import Path
import sys
import tempfile
import time

import numpy as np
import yaml

from adept_common.resources import share_file
from adept_common.robot import parse_transmission
from adept_nac import identification as ident_core
from adept_nac.control import (default_pd_gains, IdentifiedParams, motor_correction,
                               RawSettings)
from adept_nac.identification import (ACTUATORS, IdentificationError, Samples, Segment)

CONTROLLER_NODE = 'nac_controller'
READY_TIMEOUT_S = 15.0
# A segment's data must arrive within this much wall time per simulated second (lockstep
# here runs at >= 400 steps/s; far below that the graph is stalled).
WALL_PER_SIM_S = 10.0


def _unit(actuator: int, value: float) -> np.ndarray:
    vector = np.zeros(4)
    vector[actuator] = value
    return vector


def with_corrections(base: IdentifiedParams, values: dict) -> IdentifiedParams:
    """Return the parameters with new motor corrections (what commands are read with)."""
    return replace(base, dead_band=np.asarray(values['dead_band'], float),
                   motor3_scale=values['motor3_scale'],
                   motor3_offset=values['motor3_offset'],
                   motor4_offset=values['motor4_offset'],
                   motor4_threshold=values['motor4_threshold'])


def planned_segments(experiments: tuple, actuators: tuple, *, lead_m_per_rad: float) -> list:
    """Return every segment the chosen experiments will run, in order.

    The inertia test's feed-forward and the corrected commands of the motors' check are
    known only when they run; their placeholders change no target and no duration.
    """
    segments = []
    for experiment in ident_core.EXPERIMENTS:
        if experiment not in experiments:
            continue
        for a in actuators:
            if experiment == 'motors':
                segments += ident_core.motor_plan(a, lead_m_per_rad=lead_m_per_rad)
                segments += ident_core.motor_plan(a, lead_m_per_rad=lead_m_per_rad,
                                                  levels=ident_core.CHECK_LEVELS[a])
            elif experiment == 'friction':
                segments += ident_core.friction_plan(a, lead_m_per_rad=lead_m_per_rad)
            else:
                segments += ident_core.inertia_plan(a, lead_m_per_rad=lead_m_per_rad,
                                                    coulomb_ff=0.0)
    return segments


def planned_seconds(experiments: tuple, actuators: tuple, *, lead_m_per_rad: float) -> float:
    """Return the simulated time the chosen experiments take."""
    return sum(s.duration_s for s in planned_segments(experiments, actuators,
                                                      lead_m_per_rad=lead_m_per_rad))


def check_limits(rig, segments: list) -> None:
    """Refuse, before anything moves, an experiment that needs a pose beyond the limits."""
    for segment in segments:
        for q in (segment.target, segment.hand_target):
            if q is not None and not rig.within_limits(q):
                raise IdentificationError(
                    f'{ACTUATORS[segment.actuator]} {segment.experiment}: the experiment '
                    f'needs joint positions {np.round(q, 3).tolist()} outside the limits')


def run_segments(rig, segments: list, progress=None) -> dict:
    """Run segments in order; return the samples of the labelled ones by label."""
    check_limits(rig, segments)
    data = {}
    for segment in segments:
        samples = rig.run(segment)
        if progress is not None:
            progress(segment)
        if segment.label:
            data[segment.label] = samples
    return data


def run_experiments(rig, experiments: tuple, actuators: tuple, base: IdentifiedParams, *,
                    progress=None) -> dict:
    """Run and analyse the experiments: motors, then friction, then inertia (thesis ch. 3).

    The motor corrections found first are what the later experiments read their commands
    with (and, checked with the hand, what the linearised curves show); the Coulomb levels
    found by the sweeps are the inertia test's feed-forward.
    """
    lead = rig.lead_m_per_rad
    check_limits(rig, planned_segments(experiments, actuators, lead_m_per_rad=lead))
    current = base
    results = {'motors': {}, 'friction': {}, 'inertia': {}}
    if 'motors' in experiments:
        for a in actuators:
            data = run_segments(rig, ident_core.motor_plan(a, lead_m_per_rad=lead), progress)
            rows = ident_core.analyse_motor(a, data, jacobian=rig.jacobian,
                                            lead_m_per_rad=lead)
            results['motors'][a] = ident_core.fit_motor(a, rows)
        current = with_corrections(base, ident_core.corrections(results['motors'], base))
        for a in actuators:
            def correct(desired: float, a=a) -> float:
                return float(motor_correction(_unit(a, desired), current)[a])
            data = run_segments(rig, ident_core.motor_plan(
                a, lead_m_per_rad=lead, levels=ident_core.CHECK_LEVELS[a], correct=correct,
                label='check'), progress)
            rows = ident_core.analyse_motor(a, data, jacobian=rig.jacobian,
                                            lead_m_per_rad=lead, label='check')
            gravity = results['motors'][a].gravity
            results['motors'][a] = replace(results['motors'][a], check=tuple(
                (level, mean + gravity) for level, mean, *_ in rows))
    if 'friction' in experiments:
        for a in actuators:
            data = run_segments(rig, ident_core.friction_plan(a, lead_m_per_rad=lead),
                                progress)
            results['friction'][a] = ident_core.analyse_friction(a, data, current)
    if 'inertia' in experiments:
        for a in actuators:
            coulomb = results['friction'][a].coulomb if a in results['friction'] \
                else float(current.coulomb_friction[a])
            data = run_segments(rig, ident_core.inertia_plan(
                a, lead_m_per_rad=lead, coulomb_ff=coulomb), progress)
            results['inertia'][a] = ident_core.analyse_inertia(a, data['sine'], current)
    results['params'] = current
    return results


# --- rigs ------------------------------------------------------------------------------------
class OfflineRig:
    """The experiments on the closed loop (world, sensor chain, controller cycle; no ROS)."""

    def __init__(self, *, seed: int = 0, noise: bool = True) -> None:
        from adept_nac.admittance import default_gains
        from adept_sim.hand import Hand
        from assembly_rigs.closed_loop import ClosedLoop
        self.loop = ClosedLoop(mode='raw', gains=default_gains(), q0=ident_core.START_Q,
                               seed=seed, noise=noise)
        self.model = self.loop.model
        self.hand = Hand(self.loop.world, self.model)
        self.lead_m_per_rad = self.model.coupling.lead_m_per_rad

    def within_limits(self, q) -> bool:
        """Whether joint positions are inside the robot's limits."""
        return self.model.within_limits(np.asarray(q, float))

    def jacobian(self, q) -> np.ndarray:
        """Return the tip Jacobian d(x, y, z, yaw)/dq."""
        return self.model.jacobian(q)

    def run(self, segment: Segment) -> Samples:
        """Apply a segment's settings and targets, step its duration, return its samples."""
        cycle, world, coupling = self.loop.cycle, self.loop.world, self.model.coupling
        cycle.request_raw(segment.raw)
        cycle.request_gains(default_pd_gains(max_joint_velocity=list(segment.speed)))
        cycle.request_mode('raw')
        cycle.push_joint_target(self.loop.now_ns, segment.target)
        world.set_motor_power(not segment.power_off)
        if segment.hand:
            self.hand.grab()
            if segment.hand_target is not None:
                self.hand.set_target(segment.hand_target, segment.hand_speed)
        else:
            self.hand.release()
        rows = []
        steps = int(round(segment.duration_s / world.dt_s))
        limit = int(round(ident_core.POSITIONING_MAX_S / world.dt_s))
        for step in range(limit if segment.positioning else steps):
            t = world.time_s
            state = world.arm_state()
            if segment.positioning and step >= steps and ident_core.settled(
                    state.position, state.velocity, segment.target):
                return samples_of(rows, coupling)
            out = self.loop.cycle_step()
            rows.append((t, state.position, state.velocity, out.command,
                         self.loop.f_env.copy()))
        if segment.positioning:
            raise not_settled(segment)
        return samples_of(rows, coupling)

    def close(self) -> None:
        """Release the world."""
        self.loop.close()


def not_settled(segment: Segment) -> IdentificationError:
    """Return the error of a positioning move that did not settle."""
    return IdentificationError(
        f'{ACTUATORS[segment.actuator]} {segment.experiment}: the robot did not settle at '
        f'{np.round(segment.target, 4).tolist()} in {ident_core.POSITIONING_MAX_S:g} s '
        '(a limit, a collision or a stalled controller?)')


def samples_of(rows: list, coupling) -> Samples:
    """Build Samples from rows (t s, q, qd, command, wrench fx fy fz mz)."""
    if not rows:
        empty = np.zeros((0, 4))
        return Samples(np.zeros(0), empty, empty, empty, empty, empty)
    t, q, qd, command, wrench = (np.array(v) for v in zip(*rows))
    psi = np.array([coupling.actuator_positions(v) for v in q])
    psi_dot = np.array([coupling.actuator_positions(v) for v in qd])
    return Samples(t, psi, psi_dot, command, q, wrench)


class GraphRig:
    """The experiments through a running graph: ROS parameters, services and topics only."""

    def __init__(self, *, ready_timeout_s: float = READY_TIMEOUT_S) -> None:
        from assembly_rigs.identify_node import IdentifyNode
        self.node = IdentifyNode()
        self.model = self.node.model
        self.lead_m_per_rad = self.model.coupling.lead_m_per_rad
        try:
            self.node.wait_ready(ready_timeout_s)
            self.original_mode = self.node.controller_mode
            # Put back exactly what the user had: the reference speeds are shared with pd.
            self.original_speed = tuple(self.node.controller_parameter('max_joint_velocity'))
        except BaseException:
            self.node.close()
            raise
        self.holding = False
        self.power_off = False

    def within_limits(self, q) -> bool:
        """Whether joint positions are inside the robot's limits."""
        return self.model.within_limits(np.asarray(q, float))

    def jacobian(self, q) -> np.ndarray:
        """Return the tip Jacobian d(x, y, z, yaw)/dq."""
        return self.model.jacobian(q)

    def run(self, segment: Segment) -> Samples:
        """Set the raw mode's parameters and the hand, send the targets, collect the steps."""
        node = self.node
        what = f'{ACTUATORS[segment.actuator]} {segment.experiment}'
        node.set_controller(mode='raw', raw=segment.raw, speed=segment.speed)
        if segment.hand != self.holding:
            node.set_hand(segment.hand, what=what)
            self.holding = segment.hand
        if segment.power_off != self.power_off:
            self.power_off = segment.power_off      # first: a Ctrl-C in the call powers on
            node.set_motor_power(not segment.power_off, what=what)
        start_ns = node.latest_stamp_ns
        node.send_joint_target(segment.target)
        if segment.hand and segment.hand_target is not None:
            node.send_hand_target(segment.hand_target, segment.hand_speed)
        if segment.positioning:
            if not node.wait_settled(segment.target, start_ns, min_s=segment.duration_s,
                                     max_s=ident_core.POSITIONING_MAX_S,
                                     timeout_s=READY_TIMEOUT_S + WALL_PER_SIM_S
                                     * ident_core.POSITIONING_MAX_S):
                raise not_settled(segment)
            return samples_of([], self.model.coupling)
        end_ns = start_ns + int(round(segment.duration_s * 1e9))
        rows = node.collect(start_ns, end_ns,
                            timeout_s=READY_TIMEOUT_S + WALL_PER_SIM_S * segment.duration_s,
                            what=what)
        return samples_of([(stamp * 1e-9, q, qd, c, w) for stamp, q, qd, c, w in rows],
                          self.model.coupling)

    def close(self) -> None:
        """Power on, let go, put the controller back (mode, PD speeds; raw off), leave."""
        self.node.restoring = True          # also after Ctrl-C
        try:
            if self.power_off:
                self.node.set_motor_power(True, what='the end')
            if self.holding:
                self.node.set_hand(False, what='the end')
            self.node.set_controller(mode=self.original_mode or 'nac', raw=RawSettings(),
                                     speed=self.original_speed)
        except (IdentificationError, KeyboardInterrupt) as error:
            print(f'identify: could not restore the controller: {error}', file=sys.stderr)
        finally:
            self.node.close()


# --- outputs ---------------------------------------------------------------------------------
def write_atomically(path: Path, text: str) -> None:
    """Write text to path through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f'.{path.name}.', dir=path.parent)
    try:
        with os.fdopen(handle, 'w') as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def identified_yaml(data: dict, report: dict) -> str:
    """config/identified.yaml's schema, with a header saying where the values come from."""
    header = ['# Identified by `identify` (thesis ch. 3) on the running simulator.',
              f"# Experiments: {', '.join(report['experiments'])}; actuators: "
              f"{', '.join(report['actuators'])}; conservative: {report['conservative']}.",
              '# Actuator space: motor1, motor2 (N m), motor3 (N, nut travel), motor4 (N m).']
    body = yaml.safe_dump({k: (list(v) if isinstance(v, (list, tuple)) else v)
                           for k, v in data.items()}, default_flow_style=None, sort_keys=False)
    return '\n'.join(header) + '\n' + body


def make_report(results: dict, *, experiments: tuple, actuators: tuple, conservative: bool,
                base_file: str, wall_time_s: float, sim_time_s: float) -> dict:
    """Build the JSON report: every sweep point and fit, with the run's times."""
    return {'experiments': list(experiments),
            'actuators': [ACTUATORS[a] for a in actuators], 'conservative': conservative,
            'base_file': base_file, 'wall_time_s': round(wall_time_s, 1),
            'sim_time_s': round(sim_time_s, 1),
            'motors': {ACTUATORS[a]: r.as_dict() for a, r in results['motors'].items()},
            'friction': {ACTUATORS[a]: r.as_dict() for a, r in results['friction'].items()},
            'inertia': {ACTUATORS[a]: r.as_dict() for a, r in results['inertia'].items()}}


def _save(figure, axes: list, path: Path, *, title: str, xlabel: str) -> Path:
    """Label, grid and write one figure."""
    import matplotlib.pyplot as plt
    axes[0].set_title(title)
    axes[-1].set_xlabel(xlabel)
    for a in axes:
        a.grid(True)
        a.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=90)
    plt.close(figure)
    return path


def plot(results: dict, folder: Path) -> list:
    """Write PNG plots as the thesis' figures: motors (3.1-3.5), friction, the sine fits."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    units = ('N m', 'N m', 'N', 'N m')
    speed_units = ('rad/s', 'rad/s', 'm/s', 'rad/s')
    for actuator, result in results['motors'].items():
        name, unit = ACTUATORS[actuator], units[actuator]
        figure, axes = plt.subplots(figsize=(6, 4))
        c = [p.command for p in result.points]
        axes.plot(c, [p.output for p in result.points], 'o', label='output (eq. 3.1.4)')
        axes.plot(c, [p.friction for p in result.points], 'x', label='friction (eq. 3.1.5)')
        if result.check:
            axes.plot(*zip(*result.check), 's', label='output vs desired, corrected')
        line = np.linspace(min(c + [0.0]), max(c), 50)
        axes.plot(line, line, ':', color='grey', label='identity')
        axes.set_ylabel(f'effort ({unit})')
        written.append(_save(figure, [axes], folder / f'motor_{name}.png',
                             title=f'{name}: motor characterization (thesis 3.1)',
                             xlabel=f'command ({unit})'))
    for actuator, result in results['friction'].items():
        name, unit = ACTUATORS[actuator], units[actuator]
        figure, axes = plt.subplots(figsize=(6, 4))
        v = [p.speed for p in result.points]
        axes.plot(v, [p.friction for p in result.points], 'o-', label='friction (eq. 3.1.5)')
        axes.plot(v, [p.effort_positive for p in result.points], '^', label='effort, +')
        axes.plot(v, [-p.effort_negative for p in result.points], 'v', label='-effort, -')
        line = np.linspace(0.0, max(v), 20)
        axes.plot(line, result.coulomb + result.viscous * line, '--',
                  label=f'fit {result.coulomb:.3g} + {result.viscous:.3g} v')
        axes.set_ylabel(f'effort ({unit})')
        written.append(_save(figure, [axes], folder / f'friction_{name}.png',
                             title=f'{name}: Coulomb friction and gravity (thesis 3.2)',
                             xlabel=f'speed ({speed_units[actuator]})'))
    for actuator, result in results['inertia'].items():
        name, unit = ACTUATORS[actuator], units[actuator]
        figure, (top, bottom) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
        t = result.t
        top.plot(t, result.position, '.', markersize=1, label='position (data)')
        top.plot(t, result.position_fit(t), label='sine fit')
        top.set_ylabel('position')
        bottom.plot(t, result.effort, '.', markersize=1, label='effort (data)')
        bottom.plot(t, result.torque_fit(t), label='sine fit')
        bottom.set_ylabel(f'effort ({unit})')
        written.append(_save(figure, [top, bottom], folder / f'inertia_{name}.png',
                             title=f'{name}: inertia {result.inertia:.4g} (eq. 3.3.7)',
                             xlabel='time (s)'))
    return written


# --- command line ------------------------------------------------------------------------------
def parse_args(argv=None) -> argparse.Namespace:
    """Parse the command line."""
    parser = argparse.ArgumentParser(prog='identify', description=__doc__.splitlines()[0])
    parser.add_argument('experiment', choices=('all',) + ident_core.EXPERIMENTS)
    parser.add_argument('--joint', type=int, choices=(1, 2, 3, 4), action='append',
                        help='joint (actuator) 1-4 to identify (repeatable; default all)')
    parser.add_argument('--output', default='identified.yaml',
                        help='identified values (default ./identified.yaml)')
    parser.add_argument('--base', default=None,
                        help='values not identified now, and the motor corrections the '
                        'commands are read through (default: --output if it exists, else '
                        'config/identified.yaml)')
    parser.add_argument('--report', default=None, help='JSON report (default: next to '
                        '--output, .json)')
    parser.add_argument('--plots', default=None, help='folder for PNG plots (default: none)')
    parser.add_argument('--no-conservative', dest='conservative', action='store_false',
                        help="write the fitted values as they are (default: the thesis' "
                        'conservative choice, never over-compensating friction or gravity)')
    parser.add_argument('--offline', action='store_true',
                        help='run on the closed loop without ROS (no graph needed)')
    parser.add_argument('--seed', type=int, default=0, help='sensor noise seed (offline)')
    parser.add_argument('--ready-timeout', type=float, default=READY_TIMEOUT_S,
                        help='seconds to wait for the graph (default %(default)g)')
    return parser.parse_args(argv)


def main(argv=None) -> None:
    """Entry point of the identify executable."""
    args = parse_args(argv)
    experiments = ident_core.EXPERIMENTS if args.experiment == 'all' else (args.experiment,)
    actuators = tuple(sorted({j - 1 for j in (args.joint or (1, 2, 3, 4))}))
    output = Path(args.output)
    base_file = Path(args.base) if args.base else (
        output if output.is_file() else share_file('config/identified.yaml'))
    try:
        base_data = yaml.safe_load(Path(base_file).read_text())
        if not isinstance(base_data, dict):
            raise ValueError('expected the mapping of config/identified.yaml')
        base = IdentifiedParams.from_dict(base_data)
    except (OSError, ValueError, TypeError, yaml.YAMLError) as error:
        print(f'identify: cannot read {base_file}: {error}', file=sys.stderr)
        sys.exit(2)
    lead = parse_transmission(share_file('urdf/adept_one.urdf').read_text()).coupling
    total_s = planned_seconds(experiments, actuators, lead_m_per_rad=lead.lead_m_per_rad)
    bar = _progress(total_s)
    start = time.monotonic()
    rig = None
    stopped = False
    try:
        rig = OfflineRig(seed=args.seed) if args.offline else _graph_rig(args.ready_timeout)
        results = run_experiments(rig, experiments, actuators, base,
                                  progress=lambda s: bar(s.duration_s, s))
    except IdentificationError as error:
        print(f'\nidentify: {error}; {output} left untouched', file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        stopped = True
    finally:
        bar(None, None)
        if rig is not None:
            rig.close()
    if stopped:
        print(f'identify: interrupted; {output} left untouched', file=sys.stderr)
        sys.exit(130)
    report = make_report(results, experiments=experiments, actuators=actuators,
                         conservative=args.conservative, base_file=str(base_file),
                         wall_time_s=time.monotonic() - start, sim_time_s=total_s)
    data = ident_core.updated_identified(base_data, motors=results['motors'],
                                         friction=results['friction'],
                                         inertia=results['inertia'],
                                         conservative=args.conservative)
    IdentifiedParams.from_dict(data)            # what is written must load
    write_atomically(output, identified_yaml(data, report))
    report_path = Path(args.report) if args.report else output.with_suffix('.json')
    write_atomically(report_path, json.dumps(report, indent=2) + '\n')
    print(summary(report, data))
    print(f'identify: wrote {output} and {report_path}')
    if args.plots:
        for path in plot(results, Path(args.plots)):
            print(f'identify: plot {path}')


def _graph_rig(ready_timeout_s: float):
    try:
        return GraphRig(ready_timeout_s=ready_timeout_s)
    except TimeoutError as error:
        raise IdentificationError(f'the graph is not ready: {error}') from None


def summary(report: dict, data: dict) -> str:
    """Return a readable table of what was identified."""
    def cell(table: dict, key: str) -> str:
        return f' {table[key]:>9.4g}' if table else f"{'-':>10}"
    heads = ('gravity', 'gain', 'dead band', 'offset', 'coulomb', 'viscous', 'load',
             'inertia')
    lines = [f"{'actuator':9}" + ''.join(f'{h:>10}' for h in heads)]
    for name in ACTUATORS:
        m, f, i = (report[k].get(name) for k in ('motors', 'friction', 'inertia'))
        if not (m or f or i):
            continue
        lines.append(f'{name:9}' + ''.join(
            [cell(m, k) for k in ('gravity', 'gain', 'dead_band', 'offset')]
            + [cell(f, k) for k in ('coulomb', 'viscous', 'load')] + [cell(i, 'inertia')]))
    lines.append(f"written: coulomb_friction {data['coulomb_friction']}, viscous_friction "
                 f"{data.get('viscous_friction')}, gravity_load "
                 f"{data['gravity_load']}, inertia {data['inertia']}, dead_band "
                 f"{data['dead_band']}, motor3_scale {data['motor3_scale']}, motor3_offset "
                 f"{data.get('motor3_offset', 0.0)}, motor4_offset "
                 f"{data['motor4_offset']}, motor4_threshold {data['motor4_threshold']}")
    lines.append(f"sim time {report['sim_time_s']} s, wall time {report['wall_time_s']} s")
    return '\n'.join(lines)


def _progress(total_s: float):
    """Return a tqdm bar over simulated seconds (plain lines when tqdm is missing)."""
    try:
        from tqdm import tqdm
        bar = tqdm(total=round(total_s, 1), unit='sim s', dynamic_ncols=True,
                   bar_format='{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]')
    except ImportError:
        bar = None

    def advance(duration_s, segment) -> None:
        if duration_s is None:
            if bar is not None:
                bar.close()
            return
        if bar is not None:
            bar.set_description(f'{ACTUATORS[segment.actuator]} {segment.experiment}')
            bar.update(round(duration_s, 3))
        else:
            print(f'identify: {ACTUATORS[segment.actuator]} {segment.experiment} '
                  f'{segment.label or "positioning"} done', flush=True)
    return advance


if __name__ == '__main__':
    main()
