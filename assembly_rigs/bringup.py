"""bringup: start the whole graph (our stand-in for a launch file).

Separate processes by default (one per node), or every node in one process and one
EventsExecutor with --single-process. Parameter files (--params-file, repeatable) go to every
node. Ctrl-C or SIGTERM stops every child quietly (each finishes what it owns: a bag, a
result); when one child dies, bringup says which and stops the others.

Exit status: 0 when the graph was stopped by SIGINT (Ctrl-C) or SIGTERM and every child
stopped cleanly; 1 when a child died on its own (its name and code are printed) or had to be
killed.
"""

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time

from adept_common.resources import share_file
from adept_common.ros.node import STOP_REASON_ENV, stop_with_harness

# (name, module) in start order; every node but the simulator runs on sim time.
NODES = (
    ('adept_sim', 'adept_sim.sim_node'),
    ('ft_sensor', 'adept_sim.ft_sensor_node'),
    ('nac_controller', 'adept_nac.controller_node'),
    ('assembly_supervisor', 'assembly_supervisor.supervisor_node'),
)
RECORDER = ('bag_recorder', 'assembly_records.recorder_node')
STOP_GRACE_S = 5.0
POLL_S = 0.1
FIRST_TO_STOP = 'assembly_supervisor'


def parse_args(argv=None) -> argparse.Namespace:
    """Command line of bringup."""
    parser = argparse.ArgumentParser(prog='bringup', description=__doc__.splitlines()[0])
    parser.add_argument('--single-process', action='store_true',
                        help='compose every node in this process (one EventsExecutor)')
    parser.add_argument('--no-intra-process', action='store_true',
                        help='with --single-process: the lockstep topics go through the '
                        'middleware too (by default they are handed over in the process)')
    parser.add_argument('--params-file', action='append', default=[], metavar='FILE',
                        help='ROS parameter file given to every node (repeatable)')
    parser.add_argument('--record', action='store_true',
                        help='also start bag_recorder (its parameters from the files)')
    parser.add_argument('--no-default-params', action='store_true',
                        help="do not load the package's config/ft_sensor.yaml first")
    args = parser.parse_args(argv)
    if args.no_intra_process and not args.single_process:
        parser.error('--no-intra-process applies to --single-process only (separate '
                     'processes always talk through the middleware)')
    return args


def params_files(args: argparse.Namespace) -> list:
    """List the parameter files: package defaults, then the user's (later ones win)."""
    files = [] if args.no_default_params else [str(share_file('config/ft_sensor.yaml'))]
    for path in args.params_file:
        if not os.path.isfile(path):
            raise SystemExit(f'bringup: parameter file {path} does not exist')
        files.append(os.path.abspath(path))
    return files


def ros_args(name: str, files: list) -> list:
    """--ros-args for one node: the parameter files, then its clock choice."""
    args = ['--ros-args']
    for path in files:
        args += ['--params-file', path]
    args += ['-p', f"use_sim_time:={'false' if name == 'adept_sim' else 'true'}"]
    return args


def stop(children: dict) -> bool:
    """Stop the supervisor first, then every other child: SIGINT, SIGTERM, SIGKILL.

    The supervisor goes first so that a running assembly's final result (naming the cause)
    reaches the recorder before the recorder closes its bag. Returns whether every child
    stopped on the first signal.
    """
    first = {n: c for n, c in children.items() if n == FIRST_TO_STOP}
    rest = {n: c for n, c in children.items() if n != FIRST_TO_STOP}
    clean = _stop_group(first)
    return _stop_group(rest) and clean


def _stop_group(children: dict) -> bool:
    for k, sig in enumerate((signal.SIGINT, signal.SIGTERM, signal.SIGKILL)):
        live = {n: c for n, c in children.items() if c.poll() is None}
        if not live:
            return k <= 1
        for name, child in live.items():
            if k:
                print(f'bringup: {name} did not stop; sending {signal.Signals(sig).name}',
                      file=sys.stderr, flush=True)
            child.send_signal(sig)
        deadline = time.monotonic() + STOP_GRACE_S
        while time.monotonic() < deadline and any(c.poll() is None for c in live.values()):
            time.sleep(POLL_S)
    return False


def run_processes(files: list, nodes=NODES) -> int:
    """Start one process per node and watch them; return the exit status."""
    children = {}
    stopping = []

    def on_signal(signum, frame):
        stopping.append(signum)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    stop_with_harness()
    reason_file = tempfile.NamedTemporaryFile('w', prefix='fga_stop_', suffix='.txt',
                                              delete=False)
    reason_file.close()
    env = dict(os.environ, **{STOP_REASON_ENV: reason_file.name})
    code = 0
    try:
        for name, module in nodes:
            if stopping:
                break
            children[name] = subprocess.Popen([sys.executable, '-m', module]
                                              + ros_args(name, files), env=env)
        while not stopping:
            died = [(name, child.poll()) for name, child in children.items()
                    if child.poll() is not None]
            if died:
                name, exit_code = died[0]
                reason = f'{name} exited with code {exit_code}'
                with open(reason_file.name, 'w') as f:
                    f.write(reason)
                print(f'bringup: {reason}; stopping the others', file=sys.stderr, flush=True)
                code = 1
                break
            time.sleep(POLL_S)
    finally:
        clean = stop(children)
        os.unlink(reason_file.name)
    return code if clean else 1


def run_single_process(files: list, record: bool = False, intra_process: bool = True) -> int:
    """Every node in this process, one EventsExecutor, the simulator's clock loop.

    intra_process: the lockstep topics between the nodes ride an IntraProcessBus (to the
    middleware only for outside readers: the recorder, ros2 topic echo).
    """
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from adept_common.ros.intra_process import IntraProcessBus
    from adept_common.ros.node import (guard_clock, init_quietly, startup_error,
                                       STARTUP_ERRORS)

    try:
        stop_request = init_quietly(ros_args('adept_sim', files)[:-2])
    except STARTUP_ERRORS as error:
        startup_error('bringup', error)
    stop_with_harness()
    nodes = []
    try:
        from adept_nac.controller_node import ControllerNode
        from adept_sim.ft_sensor_node import FtSensorNode
        from adept_sim.sim_node import SimNode
        from assembly_supervisor.supervisor_node import SupervisorNode
        sim_time = [Parameter('use_sim_time', Parameter.Type.BOOL, True)]
        factories = [SimNode, FtSensorNode, ControllerNode, SupervisorNode]
        lockstep_nodes = tuple(factories)         # the recorder reads through the middleware
        bus = IntraProcessBus() if intra_process else None
        if record:
            from assembly_records.recorder_node import RecorderNode
            factories.append(RecorderNode)
        for factory in factories:
            kwargs = {} if factory is SimNode else {'parameter_overrides': sim_time}
            if bus is not None and factory in lockstep_nodes:
                kwargs['intra_process'] = bus
            try:
                nodes.append(factory(**kwargs))
            except STARTUP_ERRORS as error:
                startup_error(factory.__name__, error)
        executor = EventsExecutor()
        if bus is not None:
            bus.attach(executor)
        for node in nodes:
            guard_clock(node)
            executor.add_node(node)
        if bus is None:
            nodes[0].spin(executor, stop_request.running)
        else:           # a callback's exception on the bus ends the loop and is raised here
            nodes[0].spin(executor, lambda: stop_request.running() and bus.failure is None)
            bus.raise_failure()
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv=None) -> None:
    """Entry point of the bringup executable."""
    args = parse_args(argv)
    files = params_files(args)
    if args.single_process:
        code = run_single_process(files, record=args.record,
                                  intra_process=not args.no_intra_process)
    else:
        code = run_processes(files, NODES + ((RECORDER,) if args.record else ()))
    sys.exit(code)


if __name__ == '__main__':
    main()
