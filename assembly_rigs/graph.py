"""Run the node graph as real processes in an isolated ROS domain, and talk to it.

Used by the demo, the graph tests and the benchmarks: every graph gets its own
ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, and every process started is
stopped on exit, also on failure.
"""

import fcntl
import itertools
import math
import os
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

_counter = itertools.count()
DOMAIN_IDS = 100
_leases = {}          # domain id -> its lock file, held while this process lives (oldest first)
# bringup escalates SIGINT -> SIGTERM -> SIGKILL over 10 s: wait for it longer than that
# before killing the group, or a recorder still finishing its file is killed.
STOP_TIMEOUT_S = 20.0


def isolated_domain_id() -> int:
    """Pick a domain id (1..100) that no other live process holds through this function.

    Each pick keeps an exclusive lock on a file in the temporary directory for the rest of
    the process's life, so parallel test workers, a demo and a bench get different domains.
    Successive picks in one process differ too; with none left, this process's oldest pick
    is taken again (its graph is long stopped).
    """
    start = os.getpid() * 13 + next(_counter) * 7
    for k in range(DOMAIN_IDS):
        domain = 1 + (start + k) % DOMAIN_IDS
        if domain in _leases:
            continue
        lock = open(os.path.join(tempfile.gettempdir(), f'fga_ros_domain_{domain}.lock'), 'a')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:                      # another live process holds it
            lock.close()
            continue
        _leases[domain] = lock
        return domain
    if not _leases:
        raise RuntimeError(f'no free ROS domain id in 1..{DOMAIN_IDS}: all are held by other '
                           'processes')
    domain = next(iter(_leases))
    _leases[domain] = _leases.pop(domain)    # now the newest
    return domain


def isolated_env(domain_id: int) -> dict:
    """Environment of an isolated graph: own domain, localhost discovery only."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    return env


class GraphProcess:
    """bringup (or another node command) as a child process group; a context manager."""

    def __init__(self, *, domain_id: int, args: list = (), command: list = None,
                 log_path: str = None) -> None:
        self.domain_id = domain_id
        self.command = command or [sys.executable, '-m', 'assembly_rigs.bringup']
        self.command = list(self.command) + list(args)
        self.log_path = log_path
        self.process = None
        self._log = None

    def __enter__(self) -> 'GraphProcess':
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self) -> None:
        """Start the command in its own process group, stopping itself if this process dies.

        The group outlives a signal to this process's own group (Ctrl-C reaches the harness,
        which stops the graph in order); HARNESS_PID_ENV makes bringup and every node stop
        quietly once this process is gone, however it ended (a SIGKILL, a campaign
        terminating its worker).
        """
        from adept_common.ros.node import HARNESS_PID_ENV
        self._log = open(self.log_path, 'w') if self.log_path else subprocess.DEVNULL
        env = dict(isolated_env(self.domain_id), **{HARNESS_PID_ENV: str(os.getpid())})
        self.process = subprocess.Popen(self.command, env=env, stdout=self._log,
                                        stderr=subprocess.STDOUT, start_new_session=True)

    def alive(self) -> bool:
        """Whether the process still runs."""
        return self.process is not None and self.process.poll() is None

    def stop(self) -> None:
        """SIGINT the group, then SIGKILL whatever is left."""
        if self.process is None:
            return
        for sig, wait_s in ((signal.SIGINT, STOP_TIMEOUT_S), (signal.SIGKILL, STOP_TIMEOUT_S)):
            try:
                os.killpg(self.process.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.process.wait(timeout=wait_s)
                # The group may hold children that outlive bringup: make sure they are gone.
                os.killpg(self.process.pid, signal.SIGKILL)
            except ProcessLookupError:
                break
            except subprocess.TimeoutExpired:
                continue
            break
        if self._log not in (None, subprocess.DEVNULL):
            self._log.close()


def pose_errors(reached: np.ndarray, target: np.ndarray) -> tuple:
    """Position error (m) and yaw error (rad, wrapped) between two (x, y, z, yaw) poses."""
    position = float(np.linalg.norm(np.asarray(reached[:3]) - np.asarray(target[:3])))
    yaw = math.remainder(float(reached[3] - target[3]), 2.0 * math.pi)
    return position, abs(yaw)


# start_assembly with a graph to watch: each call waits this long at most, then the graph's
# process is checked again.
CALL_ATTEMPT_S = 5.0


def make_client(domain_id: int, **kwargs):
    """Create a client node in this process on the graph's domain (rclpy initialised here)."""
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    from assembly_rigs.graph_client import GraphClient
    return GraphClient(**kwargs)


class GraphExited(RuntimeError):
    """The graph's process ended while a caller waited on it (its exit code in the text)."""


def _check_running(graph, waiting_for: str) -> None:
    if graph is not None and not graph.alive():
        raise GraphExited(f'the graph exited (code {graph.process.returncode}) {waiting_for}')


def start_assembly(client, service: str, timeout_s: float, graph=None) -> str:
    """Call an /assembly/start_* service until the graph is ready; return its message.

    Refusals while the graph comes up (no data yet, sensor not tared) are retried; a refusal
    that persists past the timeout raises RuntimeError with the supervisor's reason. graph
    (a GraphProcess): GraphExited as soon as it has ended, rather than at the timeout.
    """
    deadline = time.monotonic() + timeout_s
    message = f'{service} not available'
    while time.monotonic() < deadline:
        _check_running(graph, 'before the assembly started')
        remaining = max(1.0, deadline - time.monotonic())
        try:
            response = client.call(service, timeout_s=min(remaining, CALL_ATTEMPT_S)
                                   if graph is not None else remaining)
        except TimeoutError as error:
            message = str(error)
            continue
        if response.success:
            return response.message
        message = response.message
        wait_for(lambda: False, client, 0.5)
    raise RuntimeError(f'the assembly did not start: {message}')


def recorder_receiving(client, topics=None) -> bool:
    """Whether bag_recorder's diagnostics report messages taken on its recording clock.

    Its subscriptions showing in the graph is not enough: the publishers must have matched
    them too, which can come later (a recording started before then misses its first steps),
    and one node's later than another's: so also every topic of `topics` (default the four
    lockstep topics; () for none) must have brought a message (`receiving`). Once, the
    controller's /joint_commands reached the recorder 1.5 s of sim time after /joint_states.
    """
    values = client.diagnostics.get(_recorder_status())
    return values is not None \
        and int(values.get('received', 0)) > int(values.get('held_for_clock', 0)) \
        and not _not_yet_received(values, topics)


def _not_yet_received(values: dict, topics) -> list:
    if topics is None:
        from adept_common.ros.intra_process import BUS_TOPICS
        topics = BUS_TOPICS
    receiving = set(values.get('receiving', '').split())
    return [topic for topic in topics if topic not in receiving]


def wait_recorder(client, timeout_s: float, graph=None, topics=None) -> None:
    """Spin until bag_recorder receives (recorder_receiving); RuntimeError at the timeout.

    graph (a GraphProcess): GraphExited as soon as it has ended.
    """
    deadline = time.monotonic() + timeout_s
    while not recorder_receiving(client, topics):
        _check_running(graph, 'before the recorder received anything')
        if time.monotonic() > deadline:
            values = client.diagnostics.get(_recorder_status())
            taken = values is not None and int(values.get('received', 0)) > 0
            missing = _not_yet_received(values, topics) if taken else []
            on = f' on {", ".join(missing)}' if missing else ''
            raise RuntimeError(f'the recorder received nothing{on} within {timeout_s:g} s '
                               f'(its diagnostics: {values})')
        wait_for(lambda: recorder_receiving(client, topics), client, 0.5)


def _recorder_status() -> str:
    from assembly_rigs.bringup import RECORDER
    return f'/{RECORDER[0]}'


def wait_result(client, timeout_s: float, graph=None):
    """Spin until /assembly/result carries an outcome; return it (None on timeout).

    graph (a GraphProcess): GraphExited as soon as it has ended without a result.
    """
    def done():
        return client.result is not None and client.result.get('outcome') is not None
    wait_for(lambda: done() or (graph is not None and not graph.alive()), client, timeout_s,
             period_s=0.1)
    if done():
        return client.result
    _check_running(graph, "before the assembly's result")
    return None


def wait_for(predicate, client, timeout_s: float, period_s: float = 0.02) -> bool:
    """Spin the client until predicate() holds or the wall-clock timeout passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        client.spin_once(period_s)
        if predicate():
            return True
    return False


def subscribed_by(client, topic: str, node_name: str) -> bool:
    """Whether the graph shows node_name subscribed to topic (as the client discovered it)."""
    return any(info.node_name == node_name
               for info in client.get_subscriptions_info_by_topic(topic))


def lockstep_rate(args: list, *, window_s: float = 10.0) -> float:
    """Measure steps per wall second of a graph (bringup args) from /diagnostics (1 Hz)."""
    domain = isolated_domain_id()
    with GraphProcess(domain_id=domain, args=args):
        client = make_client(domain)
        for subscription in [s for s in client.subscriptions
                             if s.topic_name in ('/joint_states', '/ft_sensor/wrench')]:
            client.destroy_subscription(subscription)   # 1 kHz topics would load the bench
        try:
            return reported_rate(client, window_s)
        finally:
            client.close()


def reported_rate(client, window_s: float, *, after_steps: int = 1000,
                  timeout_s: float = 60.0, report_timeout_s: float = 5.0) -> float:
    """Measure steps per wall second between two of adept_sim's /diagnostics reports.

    The window opens at the first report of more than after_steps steps and closes at the
    first report after window_s (window_s to window_s plus one report period): the step
    counts are exact, and each end lags its report's arrival by one spin (20 ms) at most.
    (Closing at window_s itself, as before 2026-12-24, counted the steps of the last report
    against the time since it: up to one period of 1 s too long, a rate up to 10% low.)
    """
    def report():
        return client.diagnostics.get('/adept_sim')

    def step():
        return int((report() or {}).get('step', 0))
    assert wait_for(lambda: step() > after_steps, client, timeout_s), 'graph did not start'
    first, t0 = step(), time.monotonic()
    wait_for(lambda: time.monotonic() - t0 > window_s, client, window_s + 5)
    seen = report()
    assert wait_for(lambda: report() is not seen, client, report_timeout_s), \
        'adept_sim stopped reporting'
    return (step() - first) / (time.monotonic() - t0)


def complete_bags(folder, *, exclude=()) -> list:
    """Return the MCAP files in folder that readers accept (finished), oldest first."""
    from pathlib import Path

    from assembly_records.bag import bag_info, BagError
    done = []
    for path in sorted(Path(folder).glob('*.mcap'), key=lambda p: p.stat().st_mtime):
        if path in exclude:
            continue
        try:
            bag_info(path)
        except BagError:
            continue
        done.append(path)
    return done


def wait_bags(folder, count: int, client, timeout_s: float, *, exclude=()) -> list:
    """Spin until `count` finished bags (not in exclude) are in folder; return them."""
    found = []

    def ready():
        found[:] = complete_bags(folder, exclude=exclude)
        return len(found) >= count
    wait_for(ready, client, timeout_s, period_s=0.2)
    return list(found)
