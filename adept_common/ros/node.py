"""The node idiom shared by every executable: descriptors, diagnostics, a quiet main().

Every node runs through run_node: rclpy without its own signal handlers (a KeyboardInterrupt
raised inside the C++ executor aborts the process), SIGINT and SIGTERM only ask the spin
loop to stop, so a node stops between callbacks, destroys itself while its context is valid
and finishes what it owns (a bag, a result). A start-up error prints one line, exit 1.
"""

import faulthandler
import os
import signal
import sys
import threading
import time
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

# Errors a node raises at start-up for bad input (parameters, files): one line, exit 1.
STARTUP_ERRORS = (ValueError, TypeError, KeyError, OSError, RCLError, ParameterException)
EXIT_STARTUP_ERROR = 1
# bringup writes why it stops the graph (a child that died) into the file this variable
# names; the supervisor puts it in a running assembly's final result.
STOP_REASON_ENV = 'FGA_STOP_REASON_FILE'
# How long a node that owns no file may take to stop after SIGINT or SIGTERM (StopRequest;
# a bounded wait in the stop re-arms it: allow_stop_time); below bringup's 5 s grace.
STOP_GIVE_UP_S = 3.0
# A harness that starts a graph or a node (assembly_rigs.graph.GraphProcess: tests,
# campaigns, the demo) puts its own pid here; the process it starts stops itself once that
# harness is gone, even when the harness was SIGKILLed (stop_with_harness).
HARNESS_PID_ENV = 'FGA_HARNESS_PID'
HARNESS_POLL_S = 0.5


def describe(text: str, *, read_only: bool = False, low: float = None, high: float = None,
             integer: bool = False, constraints: str = '') -> ParameterDescriptor:
    """Build a ParameterDescriptor with a description and, for scalars, a range.

    constraints: what else a value must meet (`ros2 param describe` shows it).
    """
    descriptor = ParameterDescriptor(description=text, read_only=read_only,
                                     additional_constraints=constraints)
    if low is not None and high is not None:
        if integer:
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high),
                                                     step=1)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                                  to_value=float(high))]
    return descriptor


def accept() -> SetParametersResult:
    """Return an accepting on-set-parameters result."""
    return SetParametersResult(successful=True)


def refuse(reason: str) -> SetParametersResult:
    """Return a refusing on-set-parameters result with its reason."""
    return SetParametersResult(successful=False, reason=reason)


def diagnostic_status(node: Node, *, level: bytes, message: str,
                      values: dict) -> DiagnosticStatus:
    """One DiagnosticStatus named after the node, with key/value pairs."""
    return DiagnosticStatus(level=level, name=node.get_fully_qualified_name(),
                            message=message, hardware_id='adept_one',
                            values=[KeyValue(key=str(k), value=str(v))
                                    for k, v in values.items()])


def wall_timer(node: Node, period_s: float, callback: Callable[[], None]):
    """Create a timer on the steady (wall) clock, whatever the node's use_sim_time.

    Health reports and watchdogs must keep their pace when sim time crawls or stops (a dead
    node in lockstep): a timer on sim time would fall silent exactly then.
    """
    from rclpy.clock import Clock, ClockType
    return node.create_timer(period_s, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))


def guard_clock(node: Node) -> None:
    """Refuse /clock messages rclpy's time source would raise on (a negative time).

    rclpy's TimeSource turns a /clock stamp with negative seconds into a ValueError inside
    the executor, which ends the node: one bad message from any publisher would take down
    every node on sim time. Such messages are dropped here, counted and logged.
    """
    node.refused_clock_messages = 0
    for subscription in node.subscriptions:
        if subscription.topic_name != '/clock' or subscription.raw:
            continue                # a raw subscription (a recorder's) takes any bytes
        inner = subscription.callback

        def checked(msg, inner=inner):
            if msg.clock.sec < 0:
                node.refused_clock_messages += 1
                node.get_logger().warning(f'/clock: negative time {msg.clock.sec} s refused '
                                          f'({node.refused_clock_messages} so far)',
                                          throttle_duration_sec=1.0)
                return
            inner(msg)
        subscription.callback = checked


def publish_diagnostics(node: Node, publisher, status: DiagnosticStatus) -> None:
    """Publish one status on /diagnostics, stamped with the node's clock."""
    array = DiagnosticArray()
    array.header.stamp = node.get_clock().now().to_msg()
    array.status = [status]
    publisher.publish(array)


class StopRequest:
    """Set by SIGINT or SIGTERM: the spin loop ends at its next turn (no exception).

    give_up_after_s (for nodes that own no file): if the process is still stopping that long
    after the signal, faulthandler prints `Timeout (...)!` and every thread's stack on stderr
    and exits 1, rather than waiting for bringup's SIGKILL. A watcher thread learns of the
    signal through the wakeup fd (the Python handler may never run when the main thread is
    stuck in C code) and arms faulthandler's timer, whose C thread needs no GIL: a stuck
    main thread held it when adept_sim's stop hung, and a Python timer never fired.

    A stop that waits, bounded, for something it must finish (the supervisor's final result
    acknowledged) gives itself that long with allow_stop_time(), which re-arms the timer.
    """

    installed = None                     # the process's request (signals are per process)

    def __init__(self, give_up_after_s: float = None, name: str = 'node') -> None:
        self.event = threading.Event()
        self.signal = None
        self.give_up_after_s = give_up_after_s
        self.name = name
        self._armed = False
        self._lock = threading.RLock()   # the watcher and the handler arm; allow() re-arms
        self._context_ok = False

    def install(self) -> 'StopRequest':
        """Handle SIGINT and SIGTERM by asking to stop (main thread only)."""
        if threading.current_thread() is threading.main_thread():
            StopRequest.installed = self
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, self._on_signal)
            if self.give_up_after_s is not None:
                read_fd, write_fd = os.pipe()
                os.set_blocking(write_fd, False)
                signal.set_wakeup_fd(write_fd)
                threading.Thread(target=self._watch, args=(read_fd,), daemon=True,
                                 name='stop_watchdog').start()
        return self

    def _on_signal(self, signum, frame) -> None:
        self.signal = signum
        self._arm()
        self.event.set()

    def _watch(self, read_fd: int) -> None:
        signum = os.read(read_fd, 1)[0]
        self._arm()                        # before the stop starts: it may hold the GIL
        self.signal = self.signal or signum
        self.event.set()

    def _arm(self) -> None:
        with self._lock:
            if self.give_up_after_s is not None and not self._armed:
                self._armed = True
                faulthandler.dump_traceback_later(self.give_up_after_s, exit=True,
                                                  file=sys.stderr)

    def allow(self, seconds: float) -> None:
        """Give a stop under way `seconds` from now before giving up (no stop yet: nothing)."""
        with self._lock:
            if self._armed:
                faulthandler.dump_traceback_later(seconds, exit=True, file=sys.stderr)

    def running(self) -> bool:
        """Whether to keep spinning: no stop asked and the context still valid.

        The spin loops ask once per event (1 kHz in lockstep): rclpy.ok() takes two locks
        and the context's handle, 1.7 us, so the context's validity is kept from its
        shutdown callback (0.14 us per call) and asked again only while it is not valid
        (before rclpy.init, after a shutdown: a new default context then).
        """
        if self.event.is_set():
            return False
        if not self._context_ok:
            context = rclpy.get_default_context()
            self._context_ok = context.ok()
            if self._context_ok:         # called at once if it shut down in between
                context.on_shutdown(self._on_context_shutdown)
        return self._context_ok

    def _on_context_shutdown(self) -> None:
        self._context_ok = False


def allow_stop_time(seconds: float) -> None:
    """Give a stop under way `seconds` from now: it is about to wait for what it must finish.

    Re-arms the give-up watchdog of the process's StopRequest (if it has one and a stop is
    under way); otherwise nothing.
    """
    request = StopRequest.installed
    if request is not None:
        request.allow(seconds)


def spin_executor(executor, keep_running: Callable[[], bool], period_s: float = 0.1) -> None:
    """Spin until asked to stop, with spin_once.

    EventsExecutor.spin() of rclpy 7.1.6 busy-loops at 100% CPU, never fires timers and
    ignores shutdown (measured here); spin_once with a timeout does none of that.
    """
    try:
        while keep_running():
            executor.spin_once(timeout_sec=period_s)
    except (RCLError, ExternalShutdownException):
        if keep_running():
            raise           # a real failure; at shutdown the context is gone


def check_params_files(args=None) -> None:
    """Parse every --params-file of the command line first: a YAML error is one line.

    (rcl's own parser reports only "Failed to parse global arguments" and a C source line.)
    """
    import yaml
    argv = list(sys.argv if args is None else args)
    for flag, path in zip(argv, argv[1:]):
        if flag != '--params-file':
            continue
        try:
            with open(path, encoding='utf-8') as f:
                data = yaml.safe_load(f)
        except OSError as error:
            raise ValueError(f'parameter file {path}: {error.strerror}') from None
        except yaml.YAMLError as error:
            mark = getattr(error, 'problem_mark', None)
            where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
            problem = getattr(error, 'problem', None) or 'not valid YAML'
            raise ValueError(f'parameter file {path}: YAML error{where}: {problem}') from None
        if not isinstance(data, dict) or not all(
                isinstance(v, dict) and isinstance(v.get('ros__parameters'), dict)
                for v in data.values()):
            raise ValueError(f'parameter file {path}: expected "<node name or /**>: '
                             'ros__parameters: {name: value}" at the top level')


def init_quietly(args=None, *, give_up_after_s: float = None,
                 name: str = 'node') -> StopRequest:
    """Initialise rclpy without its signal handlers and install ours; return the request."""
    check_params_files(args)
    stop = StopRequest(give_up_after_s, name).install()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return stop


def stop_with_harness(poll_s: float = HARNESS_POLL_S) -> None:
    """SIGINT this process once the harness that started it is gone (HARNESS_PID_ENV).

    Call it once SIGINT stops the process quietly (StopRequest or bringup's handler). The
    variable names the parent that started this process; a watcher thread checks every
    poll_s that it still is the parent (a dead parent's children are reparented) and then
    sends SIGINT, the same quiet stop as Ctrl-C. The variable is removed from the environment
    so that this process's own children do not watch the wrong parent. Without it: nothing.
    """
    text = os.environ.pop(HARNESS_PID_ENV, None)
    try:
        harness = int(text) if text else None
    except ValueError:
        harness = None
    if harness is None:
        return

    def watch() -> None:
        while os.getppid() == harness:
            time.sleep(poll_s)
        os.kill(os.getpid(), signal.SIGINT)
    threading.Thread(target=watch, daemon=True, name='harness_watch').start()


def startup_error(name: str, error: BaseException) -> None:
    """Print the one-line reason a node could not start, and exit 1."""
    text = str(error).strip().splitlines()
    reason = text[-1] if text else type(error).__name__
    print(f'{name}: cannot start: {reason}', file=sys.stderr, flush=True)
    sys.exit(EXIT_STARTUP_ERROR)


def run_node(factory: Callable[[], Node], args=None,
             spin: Callable[[Node, object, Callable[[], bool]], None] = None,
             name: str = None, give_up_after_s: float = None) -> None:
    """Run a node the Jazzy way: init, create, spin an EventsExecutor, clean up in finally.

    SIGINT or SIGTERM ends the spin quietly (exit 0); bad parameters at start-up print one
    line naming the problem (exit 1). give_up_after_s: see StopRequest.
    """
    from rclpy.experimental import EventsExecutor
    name = name or getattr(factory, '__name__', 'node')
    try:
        stop = init_quietly(args, give_up_after_s=give_up_after_s, name=name)
    except STARTUP_ERRORS as error:
        startup_error(name, error)
    stop_with_harness()
    node = None
    try:
        try:
            node = factory()
        except STARTUP_ERRORS as error:
            startup_error(name, error)
        guard_clock(node)
        executor = EventsExecutor()
        executor.add_node(node)
        if spin is None:
            spin_executor(executor, stop.running)
        else:
            spin(node, executor, stop.running)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
