"""bringup: start the whole graph (our stand-in for a launch file).

Separate processes by default (one per node), or every node in one process and one
EventsExecutor with --single-process. Parameter files (--params-file, repeatable) go to every
node. Ctrl-C or SIGTERM stops every child; when one child dies, bringup says which and stops
the others.
"""

import argparse
import os
import signal
import subprocess
import sys
import time

from adept_nac.resources import share_file

# (name, module) in start order; every node but the simulator runs on sim time.
NODES = (
    ('adept_sim', 'adept_sim.sim_node'),
    ('ft_sensor', 'adept_sim.ft_sensor_node'),
    ('nac_controller', 'adept_nac.controller_node'),
    ('assembly_supervisor', 'assembly_supervisor.supervisor_node'),
)
RECORDER = ('bag_recorder', 'assembly_supervisor.recorder_node')
STOP_GRACE_S = 5.0
POLL_S = 0.1


def parse_args(argv=None) -> argparse.Namespace:
    """Command line of bringup."""
    parser = argparse.ArgumentParser(prog='bringup', description=__doc__.splitlines()[0])
    parser.add_argument('--single-process', action='store_true',
                        help='compose every node in this process (one EventsExecutor)')
    parser.add_argument('--params-file', action='append', default=[], metavar='FILE',
                        help='ROS parameter file given to every node (repeatable)')
    parser.add_argument('--record', action='store_true',
                        help='also start bag_recorder (its parameters from the files)')
    parser.add_argument('--no-default-params', action='store_true',
                        help="do not load the package's config/ft_sensor.yaml first")
    return parser.parse_args(argv)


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


def stop(children: dict) -> None:
    """SIGINT every live child, then SIGTERM, then SIGKILL after the grace period."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        live = {n: c for n, c in children.items() if c.poll() is None}
        if not live:
            return
        for child in live.values():
            child.send_signal(sig)
        deadline = time.monotonic() + STOP_GRACE_S
        while time.monotonic() < deadline and any(c.poll() is None for c in live.values()):
            time.sleep(POLL_S)


def run_processes(files: list, nodes=NODES) -> int:
    """Start one process per node and watch them."""
    children = {}
    stopping = []

    def on_signal(signum, frame):
        stopping.append(signum)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        for name, module in nodes:
            children[name] = subprocess.Popen([sys.executable, '-m', module]
                                              + ros_args(name, files))
        while not stopping:
            for name, child in children.items():
                code = child.poll()
                if code is not None:
                    print(f'bringup: {name} exited with code {code}; stopping the others',
                          file=sys.stderr, flush=True)
                    stop(children)
                    return 1
            time.sleep(POLL_S)
        return 0
    finally:
        stop(children)


def run_single_process(files: list, record: bool = False) -> int:
    """Every node in this process, one EventsExecutor, the simulator's clock loop."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from adept_nac.controller_node import ControllerNode
    from adept_sim.ft_sensor_node import FtSensorNode
    from adept_sim.sim_node import SimNode
    from assembly_supervisor.supervisor_node import SupervisorNode

    rclpy.init(args=ros_args('adept_sim', files)[:-2])
    nodes = []
    try:
        sim_time = [Parameter('use_sim_time', Parameter.Type.BOOL, True)]
        nodes.append(SimNode())
        nodes.append(FtSensorNode(parameter_overrides=sim_time))
        nodes.append(ControllerNode(parameter_overrides=sim_time))
        nodes.append(SupervisorNode(parameter_overrides=sim_time))
        if record:
            from assembly_supervisor.recorder_node import RecorderNode
            nodes.append(RecorderNode(parameter_overrides=sim_time))
        executor = EventsExecutor()
        for node in nodes:
            executor.add_node(node)
        nodes[0].spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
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
        code = run_single_process(files, record=args.record)
    else:
        code = run_processes(files, NODES + ((RECORDER,) if args.record else ()))
    sys.exit(code)


if __name__ == '__main__':
    main()
