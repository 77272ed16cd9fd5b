"""bag: inspect, repair, plot, render and re-drive recorded runs (rosbag2-layout MCAP).

Commands:
- info FILE: topics, types, counts, rates, duration, size, metadata.
- recover FILE [OUT]: copy every complete chunk of a truncated file into OUT.
- plot FILE [--out DIR] [--series TOPIC:FIELD]: z force / z position and yaw / z moment
  versus time with the supervisor's transitions (thesis Fig. 4.5, 4.6, 5.11), plus curves
  of any numeric field.
- render FILE [--out F.gif]: the run in 3D (PyBullet camera) as an animated GIF.
- redrive FILE [--param NAME=VALUE]: feed the recorded wrench and joint states to the
  supervisor's automaton offline and compare its discrete states with the recorded ones.
The task (which registered assembly, its seed and variant) always comes from the bag.
"""

import argparse
import json
from pathlib import Path
import sys

import numpy as np

from adept_common.frames import BASE_FRAME, UNTARED_FRAME
from adept_common.robot import JOINT_NAMES
from adept_common.timebase import NANOSECONDS as NS
from assembly_records.bag import bag_info, BagError, decode as _decode, read_messages


def _stamp(msg) -> int:
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


def cmd_info(args) -> int:
    """Print a bag's summary."""
    info = bag_info(args.file)
    print(f"file      {info['path']}")
    print(f"size      {info['size_bytes'] / 1e6:.2f} MB, {info['chunks']} chunks")
    print(f"messages  {info['messages']}")
    print(f"duration  {info['duration_s']:.3f} s (log time {info['start_ns'] / NS:.3f} .. "
          f"{info['end_ns'] / NS:.3f} s)")
    print(f"{'topic':<28}{'type':<40}{'count':>8}{'rate Hz':>10}  qos")
    for topic, t in sorted(info['topics'].items()):
        print(f"{topic:<28}{t['type']:<40}{t['count']:>8}{t['rate_hz']:>10.1f}  "
              f"{t['reliability']}/{t['durability']}")
    for name, values in info['metadata'].items():
        print(f'metadata {name}: {json.dumps(values)}')
    return 0


def cmd_recover(args) -> int:
    """Recover a truncated bag."""
    from assembly_records.bag import recover
    result = recover(args.file, args.out)
    print(f"recovered {result['messages']} messages into {result['path']}"
          + (' (the incomplete tail was dropped)' if result['dropped_tail'] else ''))
    for topic, count in sorted(result['topics'].items()):
        print(f'  {topic}: {count}')
    return 0


def load_run(path) -> dict:
    """Decode what plots, renders and re-drives need from a bag (arrays keyed by name)."""
    from adept_common.resources import share_file
    from adept_common.robot import RobotModel
    from adept_common.ros.fast_cdr import joint_state_layout, wrench_stamped_layout
    from adept_common.ros.messages import decode_wrench, joint_order
    model = RobotModel.from_file(share_file('urdf/adept_one.urdf'))
    run = {'joints': {}, 'wrench': {}, 'events': [], 'task': None, 'result': None,
           'markers': []}
    topics = ['/joint_states', '/ft_sensor/wrench', '/assembly/events', '/scene/task',
              '/assembly/result', '/scene/markers']
    present = [t for t in topics if t in bag_info(path)['topics']]
    # The nodes' lockstep layouts first (no message objects), any other the normal way.
    joint_layout = joint_state_layout(JOINT_NAMES, position=4, velocity=4, effort=4)
    wrench_layouts = {BASE_FRAME: wrench_stamped_layout(BASE_FRAME)}
    for message in read_messages(path, topics=present):
        if message.topic == '/joint_states':
            fast = joint_layout.decode(message.data)
            if fast is not None:
                run['joints'][fast[0]] = fast[1]['position']
            else:
                msg = _decode(message)
                order = joint_order(tuple(msg.name))
                if order is not None:
                    run['joints'][_stamp(msg)] = np.array(msg.position)[order]
            continue
        if message.topic == '/ft_sensor/wrench':
            decoded = decode_wrench(wrench_layouts, message.data)
            if decoded is None:
                raise BagError(f'{path}: a /ft_sensor/wrench message is not a WrenchStamped')
            stamp_ns, wrench, frame = decoded
            if frame != UNTARED_FRAME:
                run['wrench'][stamp_ns] = wrench[[0, 1, 2, 5]]
            continue
        if message.topic == '/scene/markers':      # large: decoded where a frame needs them
            run['markers'].append((message.log_time_ns, message))
            continue
        msg = _decode(message)
        if message.topic == '/assembly/events':
            run['events'].append(json.loads(msg.data))
        elif message.topic == '/scene/task':
            data = json.loads(msg.data)
            if data.get('name'):
                run['task'] = msg.data
        else:
            run['result'] = json.loads(msg.data)
    stamps = sorted(run['joints'])
    run['t'] = np.array(stamps) / NS
    run['pose'] = np.array([model.forward_kinematics(run['joints'][s]) for s in stamps]) \
        if stamps else np.zeros((0, 4))
    wstamps = sorted(run['wrench'])
    run['wt'] = np.array(wstamps) / NS
    run['w'] = np.array([run['wrench'][s] for s in wstamps]) if wstamps else np.zeros((0, 4))
    return run


def _field(msg, path: str) -> float:
    value = msg
    for part in path.split('.'):
        if '[' in part:
            name, index = part[:-1].split('[')
            value = getattr(value, name)[int(index)]
        else:
            value = getattr(value, part)
    return float(value)


def cmd_plot(args) -> int:
    """Write the PNG figures of a run."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    run = load_run(args.file)
    out = Path(args.out or Path(args.file).with_suffix(''))
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(args.file).stem
    written = []
    events = [e for e in run['events'] if e.get('event') != 'start']

    def mark(ax):
        for e in events:
            ax.axvline(e['time'], color='0.6', lw=0.6, ls='--')
        if events:
            top = ax.get_ylim()[1]
            for e in events:
                ax.text(e['time'], top, e['to'].split('/')[0], rotation=90, fontsize=6,
                        va='top', ha='right', color='0.3')

    figures = (('force_z', 'z force and z position (thesis Fig. 4.5, 5.11)',
                (run['wt'], run['w'][:, 2] if len(run['w']) else [], 'Fz (N)'),
                (run['t'], run['pose'][:, 2] * 1e3 if len(run['pose']) else [], 'z (mm)')),
               ('moment_z', 'z rotation and z moment (thesis Fig. 4.6)',
                (run['t'], np.degrees(run['pose'][:, 3]) if len(run['pose']) else [],
                 'yaw (deg)'),
                (run['wt'], run['w'][:, 3] if len(run['w']) else [], 'Mz (N m)')))
    for name, title, upper, lower in figures:
        if not len(upper[0]) and not len(lower[0]):
            continue
        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(9, 5.5))
        for ax, (t, y, label) in zip(axes, (upper, lower)):
            ax.plot(t, y, lw=0.8)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            mark(ax)
        axes[0].set_title(f'{stem}: {title}', fontsize=9)
        axes[1].set_xlabel('sim time (s)')
        path = out / f'{stem}_{name}.png'
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    for series in args.series or []:
        topic, _, field = series.partition(':')
        if not field:
            raise BagError('--series needs TOPIC:FIELD (e.g. /nac/state:position[2]), got '
                           f"'{series}'")
        t, y = [], []
        for message in read_messages(args.file, topics=[topic]):
            try:
                y.append(_field(_decode(message), field))
            except (AttributeError, IndexError, TypeError, ValueError) as error:
                raise BagError(f'{topic}: no numeric field {field} ({error})') from None
            t.append(message.log_time_ns / NS)
        if not t:
            raise BagError(f'no messages on {topic}')
        fig, ax = plt.subplots(figsize=(9, 3))
        ax.plot(t, y, lw=0.8)
        ax.set_ylabel(field)
        ax.set_xlabel('log time (s)')
        ax.set_title(f'{stem}: {topic} {field}', fontsize=9)
        ax.grid(alpha=0.3)
        mark(ax)
        safe = (topic + '_' + field).strip('/').replace('/', '_').replace('[', '_') \
            .replace(']', '').replace('.', '_')
        path = out / f'{stem}_{safe}.png'
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    if not written:
        raise BagError(f'{args.file}: nothing to plot (no /joint_states or /ft_sensor/wrench)')
    for path in written:
        print(f'wrote {path}')
    return 0


def cmd_render(args) -> int:
    """Render the run as an animated GIF from a PyBullet camera."""
    from assembly_records.render import render_gif
    run = load_run(args.file)
    out = Path(args.out or Path(args.file).with_suffix('.gif'))
    frames = render_gif(run, out, fps=args.fps, speed=args.speed, width=args.width,
                        height=args.height, max_frames=args.max_frames)
    print(f'wrote {out} ({frames} frames)')
    return 0


def redrive(run: dict, overrides: dict = None) -> dict:
    """Feed a recorded run's sensed data to the automaton; compare the transitions.

    The assembly, its task and its parameters come from the bag (/scene/task and
    /assembly/result, which records every parameter since 0.3; a bag without them re-drives
    with today's defaults); overrides change assembly parameters (a strategy regression test).
    Returns {'recorded': [...], 'replayed': [...], 'match': bool, 'first_difference'}.
    """
    from adept_common.resources import share_file
    from adept_common.robot import RobotModel
    from assembly_supervisor.automaton import Sense
    from assembly_supervisor.spec import load
    if run['task'] is None or run['result'] is None:
        raise BagError('re-drive needs /scene/task and /assembly/result in the bag')
    starts = [e['time'] for e in run['events'] if e.get('event') == 'start']
    if 'start_time_s' in run['result']:
        starts.append(run['result']['start_time_s'])
    if not starts:
        raise BagError('re-drive needs the start time (/assembly/events or the result)')
    start_t = max(starts)
    recorded = [(e['from'], e['to'], e['event'])
                for e in run['events'] if e['time'] >= start_t - 1e-9 and e['event'] != 'start']
    spec, fixture_spec = load(json.loads(run['task'])['name'])
    known = set(spec.params.__dataclass_fields__)
    # The parameters the run used (recorded since 0.3; older bags: the defaults of today).
    values = {k: v for k, v in (run['result'].get('parameters') or {}).items() if k in known}
    values.update({k: run['result'][k] for k in ('strategy', 'controller', 'rcc')
                   if k in known and run['result'].get(k)})
    values.update(overrides or {})
    assembly = spec.run(fixture_spec.task_from_json(run['task']), spec.create_params(**values))
    model = RobotModel.from_file(share_file('urdf/adept_one.urdf'))
    replayed = []
    started = False
    for stamp in sorted(set(run['joints']) & set(run['wrench'])):
        t = stamp / NS
        if t < start_t - 1e-9:
            continue
        sense = Sense(t=t, pose=model.forward_kinematics(run['joints'][stamp]),
                      wrench=run['wrench'][stamp])
        if not started:
            assembly.start(sense)
            started = True
        _, records = assembly.tick(sense)
        replayed += [(r.source, r.target, r.event) for r in records]
        if assembly.finished:
            break
    first = next((i for i, (a, b) in enumerate(zip(recorded, replayed)) if a != b), None)
    if first is None and len(recorded) != len(replayed):
        first = min(len(recorded), len(replayed))
    return {'recorded': recorded, 'replayed': replayed, 'match': first is None,
            'first_difference': first, 'outcome': assembly.automaton.outcome}


def cmd_redrive(args) -> int:
    """Re-drive the automaton from a bag and report."""
    overrides = {}
    for item in args.param or []:
        name, sep, value = item.partition('=')
        if not sep:
            raise BagError(f"--param needs NAME=VALUE, got '{item}'")
        try:
            overrides[name] = json.loads(value)
        except json.JSONDecodeError:
            overrides[name] = value
    try:
        report = redrive(load_run(args.file), overrides)
    except ValueError as error:                   # a bad parameter, an unknown assembly
        raise BagError(str(error)) from None
    for i, (a, b) in enumerate(zip(report['recorded'], report['replayed'])):
        flag = '' if a == b else '   <-- differs'
        print(f'{i:>3} {a[0]:>28} -> {a[1]:<28} {a[2]:<18}|  {b[0]} -> {b[1]} {b[2]}{flag}')
    print(f"recorded {len(report['recorded'])} transitions, re-driven "
          f"{len(report['replayed'])}: " + ('same sequence' if report['match'] else
                                            f"differ from #{report['first_difference']}"))
    return 0 if report['match'] else 1


def main(argv=None) -> None:
    """Entry point of the bag executable."""
    parser = argparse.ArgumentParser(prog='bag', description=__doc__.splitlines()[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog='\n'.join(__doc__.splitlines()[2:]))
    sub = parser.add_subparsers(dest='command', required=True)
    p = sub.add_parser('info', help='summary of a bag')
    p.add_argument('file')
    p.set_defaults(func=cmd_info)
    p = sub.add_parser('recover', help='recover a truncated bag')
    p.add_argument('file')
    p.add_argument('out', nargs='?')
    p.set_defaults(func=cmd_recover)
    p = sub.add_parser('plot', help='PNG figures of a run')
    p.add_argument('file')
    p.add_argument('--out', help='folder (default: beside the bag, named after it)')
    p.add_argument('--series', action='append', metavar='TOPIC:FIELD',
                   help='an extra figure of a numeric field, e.g. /nac/state:position[2]')
    p.set_defaults(func=cmd_plot)
    p = sub.add_parser('render', help='animated GIF of the run')
    p.add_argument('file')
    p.add_argument('--out')
    p.add_argument('--fps', type=float, default=10.0)
    p.add_argument('--speed', type=float, default=2.0, help='sim seconds per wall second')
    p.add_argument('--width', type=int, default=320)
    p.add_argument('--height', type=int, default=240)
    p.add_argument('--max-frames', type=int, default=300)
    p.set_defaults(func=cmd_render)
    p = sub.add_parser('redrive', help='re-drive the supervisor from a bag')
    p.add_argument('file')
    p.add_argument('--param', action='append', metavar='NAME=VALUE',
                   help='an assembly parameter to change, e.g. strategy=improved (a strategy '
                   'regression test)')
    p.set_defaults(func=cmd_redrive)
    args = parser.parse_args(argv)
    try:
        sys.exit(args.func(args))
    except BagError as error:
        print(f'bag {args.command}: {error}', file=sys.stderr)
        sys.exit(1)


if __name__ == '__main__':
    main()
