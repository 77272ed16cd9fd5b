"""bag_recorder: record topics into rosbag2-compatible MCAP files (assembly_supervisor.bag).

Discovers topics every discovery_period_s and subscribes raw (no deserialize/serialize round
trip) to those selected: all, a list, a regex, minus exclusions; each with the publishers'
QoS (latched topics transient local). log_time is the receive time on the recording clock:
sim time under use_sim_time, interpolated between /clock ticks at the measured rate;
publish_time is the message's stamp when its first field is a header or a time.
Services ~/start, ~/stop, ~/pause, ~/resume; splits by size or duration; in per_assembly
mode one file per assembly (named after task, seed and time), closed with the result as MCAP
metadata once the stamped streams live at the result's end time have delivered that step
(they come from other processes than the result and may arrive after it; at most
END_GRACE_S of wall time). SIGINT/SIGTERM finish the file.
"""

import json
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from std_srvs.srv import Trigger

from adept_common.ros.messages import stamp_to_ns
from adept_common.ros.node import (accept, describe, diagnostic_status, publish_diagnostics,
                                   refuse, run_node, spin_executor, wall_timer)
from assembly_records.bag import (BagError, BagWriter, leading_stamp_ns, message_class,
                                  stamp_first)
from assembly_records.policy import (assembly_file_name, PolicyError, SimClock, split_path,
                                     SplitPolicy, TopicSelection, unique_base)

RESULT_TOPIC = '/assembly/result'
COMPRESSIONS = ('zstd', 'lz4', 'none')
DEPTH = 1000                    # 1 kHz topics: room for a second of backlog
END_GRACE_S = 1.0               # wall time an ended assembly's file waits for its last step
LIVE_WINDOW_NS = 50_000_000     # a stream last stamped this close to the end is live


def qos_dict(profile) -> dict:
    """Return a QoS profile as the dict bag.qos_metadata writes."""
    return {'history': 'keep_all' if profile.history == HistoryPolicy.KEEP_ALL else 'keep_last',
            'depth': int(profile.depth),
            'reliability': 'best_effort' if profile.reliability
            == ReliabilityPolicy.BEST_EFFORT else 'reliable',
            'durability': 'transient_local' if profile.durability
            == DurabilityPolicy.TRANSIENT_LOCAL else 'volatile'}


class RecorderNode(Node):
    """Subscribes to the selected topics and writes them into MCAP files."""

    def __init__(self, **kwargs) -> None:
        super().__init__('bag_recorder', **kwargs)
        p = self.declare_parameter
        p('output', 'bags', describe('folder of the bags', read_only=True))
        p('name', 'run', describe('file name prefix (time and split index follow)'))
        p('topics', Parameter.Type.STRING_ARRAY,
          describe('topics to record (exact names); unset: every topic'))
        p('regex', '', describe('record topics matching this regex (with or without topics)'))
        p('exclude', Parameter.Type.STRING_ARRAY, describe('topics never recorded'))
        p('exclude_regex', '', describe('topics matching this regex are never recorded'))
        p('split_size_mb', 0.0, describe('start a new file past this size (0: never)',
                                         low=0.0, high=1e6))
        p('split_duration_s', 0.0, describe('start a new file past this duration of '
                                            'recording-clock time (0: never)', low=0.0,
                                            high=1e9))
        p('compression', 'zstd', describe(f"chunk compression: {', '.join(COMPRESSIONS)}",
                                          read_only=True))
        p('chunk_size_kb', 64, describe('chunk size (small chunks replay on time)',
                                        read_only=True, low=1, high=65536, integer=True))
        p('autostart', True, describe('open a file at start (not in per_assembly mode)',
                                      read_only=True))
        p('per_assembly', False, describe('one file per assembly, from /assembly/result',
                                          read_only=True))
        p('discovery_period_s', 0.5, describe('wall period of topic discovery',
                                              read_only=True, low=0.05, high=60.0))
        self.output = self.get_parameter('output').value
        self.compression = self.get_parameter('compression').value
        if self.compression not in COMPRESSIONS:
            raise ValueError(f'compression must be one of {COMPRESSIONS}')
        self.chunk_size = self.get_parameter('chunk_size_kb').value * 1024
        self.per_assembly = self.get_parameter('per_assembly').value
        self.selection = self._selection({})
        self.split = SplitPolicy(self.get_parameter('split_size_mb').value,
                                 self.get_parameter('split_duration_s').value)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.sim_clock = SimClock() if self.get_parameter('use_sim_time').value else None
        self.writer = None
        self.paused = False
        self.files = []
        self.split_index = 0
        self.base_name = None
        self.ending = None              # an ended assembly's file waiting for its last step
        self.file_stamps = {}           # stamped topic -> (last stamp, last period) in the file
        self.subscribed = {}            # topic -> (type, qos dicts, stamp first?)
        self.received = {}
        self.written = {}
        self.errors = 0
        self.before_clock = []          # (topic, data) received before the first /clock
        self.latched_topics = set()
        self.latched = {}               # topic -> (data, log ns) of its last message
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        if self.sim_clock is not None:
            # As deep as the recorded topics: behind, the clock keeps pace with the data
            # it times instead of dropping ticks and running ahead of the backlog.
            self.create_subscription(Clock, '/clock', self._on_clock, QoSProfile(depth=DEPTH))
        for name, callback in (('start', self._on_start), ('stop', self._on_stop),
                               ('pause', self._on_pause), ('resume', self._on_resume)):
            self.create_service(Trigger, f'~/{name}', callback)
        wall_timer(self, self.get_parameter('discovery_period_s').value, self._discover)
        wall_timer(self, 1.0, self._publish_diagnostics)
        wall_timer(self, 0.1, self._check_ending)
        if self.get_parameter('autostart').value and not self.per_assembly:
            self._open(self.get_parameter('name').value)
        self._discover()

    # --- selection ---------------------------------------------------------------------
    def _array(self, name: str, overrides: dict) -> list:
        if name in overrides:
            return list(overrides[name] or [])
        try:
            return list(self.get_parameter(name).value or [])
        except ParameterUninitializedException:
            return []

    def _selection(self, overrides: dict) -> TopicSelection:
        def value(name):
            return overrides.get(name, self.get_parameter(name).value)
        return TopicSelection.create(topics=self._array('topics', overrides),
                                     regex=value('regex'),
                                     exclude=self._array('exclude', overrides),
                                     exclude_regex=value('exclude_regex'))

    def selected(self, topic: str) -> bool:
        """Whether a topic is recorded under the current selection."""
        return self.selection.selected(topic)

    def _on_set_parameters(self, params):
        overrides = {p.name: p.value for p in params}
        try:
            if any(n in overrides for n in ('topics', 'regex', 'exclude', 'exclude_regex')):
                selection = self._selection(overrides)
            else:
                selection = self.selection
            split = SplitPolicy(overrides.get('split_size_mb', self.split.size_mb),
                                overrides.get('split_duration_s', self.split.duration_s))
        except PolicyError as error:
            return refuse(str(error))
        # Read on every message: kept as attributes, not looked up per message.
        self.selection, self.split = selection, split
        return accept()

    # --- discovery and recording ---------------------------------------------------------
    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subscribed or not self.selected(topic):
                continue
            if len(types) != 1:
                self.get_logger().warning(f'{topic} has several types {types}: not recorded',
                                          once=True)
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            offered = [qos_dict(info.qos_profile) for info in publishers]
            latched = all(q['durability'] == 'transient_local' for q in offered)
            reliable = all(q['reliability'] == 'reliable' for q in offered)
            qos = QoSProfile(depth=DEPTH, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                             else DurabilityPolicy.VOLATILE)
            type_name = types[0]
            try:
                cls = message_class(type_name)
                first = stamp_first(type_name)
            except (ImportError, AttributeError, BagError) as error:
                self.get_logger().warning(f'{topic}: cannot record {type_name} ({error})',
                                          once=True)
                continue
            self.subscribed[topic] = (type_name, offered, first)
            if latched:
                self.latched_topics.add(topic)
            self.received[topic] = self.written[topic] = 0
            self.create_subscription(cls, topic, lambda data, t=topic: self._on_message(t, data),
                                     qos, raw=True)
            if self.writer is not None:
                self._add_topic(topic)

    def _add_topic(self, topic: str) -> None:
        type_name, offered, _ = self.subscribed[topic]
        self.writer.add_topic(topic, type_name, offered)

    def _now_ns(self) -> int:
        return self.sim_clock.now() if self.sim_clock is not None else time.time_ns()

    def _on_clock(self, msg: Clock) -> None:
        self.sim_clock.tick(stamp_to_ns(msg.clock))
        if self.before_clock:
            # Messages that came before the first /clock: received "now", as far as we know.
            waiting, self.before_clock = self.before_clock, []
            for topic, data in waiting:
                self._dispatch(topic, data, self.sim_clock.now())

    def _on_message(self, topic: str, data: bytes) -> None:
        self.received[topic] += 1
        if self.sim_clock is not None and self.sim_clock.sim_ns is None:
            self.before_clock.append((topic, data))
            return
        self._dispatch(topic, data, self._now_ns())

    def _dispatch(self, topic: str, data: bytes, log_ns: int) -> None:
        if self.per_assembly and topic == RESULT_TOPIC:
            self._assembly_result(data, log_ns)
            return
        self._write(topic, data, log_ns)

    def _write(self, topic: str, data: bytes, log_ns: int) -> None:
        if topic in self.latched_topics:
            self.latched[topic] = (data, log_ns)      # repeated at the start of each file
        if self.writer is None or self.paused:
            return
        first = self.subscribed[topic][2]
        publish_ns = leading_stamp_ns(data) if first else log_ns
        if self.ending is not None and first and not self._before_end(topic, publish_ns):
            self._close_if_complete()
            return
        try:
            if topic not in self.writer.channels:
                self._add_topic(topic)
            self.writer.write(topic, data, log_ns, publish_ns)
        except (BagError, OSError, ValueError) as error:
            self.errors += 1
            self.get_logger().error(f'write failed on {topic}: {error}',
                                    throttle_duration_sec=1.0)
            return
        self.written[topic] += 1
        if first:
            last = self.file_stamps.get(topic, (None, None))[0]
            self.file_stamps[topic] = (publish_ns, None if last is None else publish_ns - last)
        if self.ending is not None:
            self._close_if_complete()
        else:
            self._maybe_split()

    def _before_end(self, topic: str, stamp_ns: int) -> bool:
        """While an ended assembly's file waits: whether this stamped message belongs in it."""
        if stamp_ns >= self.ending['end_ns']:
            self.ending['waiting'].discard(topic)          # this stream reached the end
        return stamp_ns <= self.ending['end_ns']

    def _close_if_complete(self) -> None:
        if self.ending is not None and not self.ending['waiting']:
            self._close()

    def _check_ending(self) -> None:
        if self.ending is not None and time.monotonic() > self.ending['deadline']:
            waiting = sorted(self.ending['waiting'])
            self.get_logger().warning(f'closing {self.writer.path} without the last step of '
                                      f'{waiting} ({END_GRACE_S} s after the result)')
            self._close()

    def _maybe_split(self) -> None:
        w = self.writer
        if self.split.due(w.bytes_written, w.first_ns, w.last_ns):
            self.split_index += 1
            self._close()
            self._open(self.base_name, split=True)

    def _assembly_result(self, data: bytes, log_ns: int) -> None:
        from rclpy.serialization import deserialize_message
        result = json.loads(deserialize_message(data, String).data)
        if result.get('outcome') is None:              # an assembly starts
            if self.writer is not None:
                self._close()
            self.split_index = 0
            self._open(assembly_file_name(result))
            self._write(RESULT_TOPIC, data, log_ns)
        elif self.writer is not None:                 # it ended: result, metadata, close
            self._write(RESULT_TOPIC, data, log_ns)
            self.writer.add_metadata('assembly_result', {
                k: json.dumps(v) if isinstance(v, (dict, list)) else v
                for k, v in result.items()})
            self._end_assembly(result)

    def _end_assembly(self, result: dict) -> None:
        """Close now, or once the live stamped streams have delivered the end's step.

        The result comes from the supervisor; the joint states and wrench the supervisor
        decided on come from the simulator and the sensor, and may be received after it.
        """
        end_s = result.get('end_time_s')
        if end_s is None:                   # a result without its end time (before 0.3)
            self._close()
            return
        end_ns = round(end_s * 1e9)
        # A live stream whose next message, at its pace, is due by the end has one to come.
        waiting = {t for t, (last, period) in self.file_stamps.items()
                   if period and end_ns - LIVE_WINDOW_NS <= last < end_ns
                   and last + period <= end_ns}
        if not waiting:
            self._close()
            return
        self.ending = {'end_ns': end_ns, 'waiting': waiting,
                       'deadline': time.monotonic() + END_GRACE_S}

    # --- files ---------------------------------------------------------------------------
    def _open(self, name: str, split: bool = False) -> None:
        if not split:
            self.base_name = unique_base(self.output, name)
            self.split_index = 0
        path = split_path(self.output, self.base_name, self.split_index)
        self.writer = BagWriter(path, compression=self.compression, chunk_size=self.chunk_size)
        for topic in self.subscribed:
            self._add_topic(topic)
        # Latched topics (the task, the state) start every file, as a late subscriber sees.
        for topic, (data, log_ns) in sorted(self.latched.items(), key=lambda i: i[1][1]):
            if topic != RESULT_TOPIC:
                self.writer.write(topic, data, log_ns, leading_stamp_ns(data)
                                  if self.subscribed[topic][2] else log_ns)
        self.files.append(path)
        self.get_logger().info(f'recording to {path}')

    def _close(self) -> None:
        if self.writer is None:
            return
        writer, self.writer = self.writer, None
        self.ending, self.file_stamps = None, {}
        writer.close()
        self.get_logger().info(f'closed {writer.path}: {writer.count} messages '
                               f'({sum(self.received.values())} received on '
                               f'{len(self.subscribed)} topics since the start)')

    # --- services --------------------------------------------------------------------------
    def _on_start(self, request, response):
        if self.writer is not None:
            response.success, response.message = False, f'already recording to {self.files[-1]}'
        else:
            self._open(self.get_parameter('name').value)
            self.paused = False
            response.success, response.message = True, f'recording to {self.files[-1]}'
        return response

    def _on_stop(self, request, response):
        if self.writer is None:
            response.success, response.message = False, 'not recording'
        else:
            path = self.files[-1]
            self._close()
            response.success, response.message = True, f'closed {path}'
        return response

    def _on_pause(self, request, response):
        response.success = self.writer is not None and not self.paused
        response.message = 'paused' if response.success else 'not recording, or paused'
        self.paused = self.paused or response.success
        return response

    def _on_resume(self, request, response):
        response.success = self.paused
        response.message = 'resumed' if self.paused else 'not paused'
        self.paused = False
        return response

    def _publish_diagnostics(self) -> None:
        level = DiagnosticStatus.WARN if self.errors else DiagnosticStatus.OK
        state = 'paused' if self.paused else ('recording' if self.writer else 'idle')
        values = {'state': state, 'file': self.files[-1] if self.files else '',
                  'topics': len(self.subscribed), 'received': sum(self.received.values()),
                  'written': sum(self.written.values()), 'write_errors': self.errors,
                  'held_for_clock': len(self.before_clock),
                  'files': len(self.files),
                  # the topics that brought a message so far (wait_recorder waits on them)
                  'receiving': ' '.join(sorted(t for t, n in self.received.items() if n))}
        publish_diagnostics(self, self.diag_pub, diagnostic_status(
            self, level=level, message=state, values=values))

    def destroy_node(self) -> None:
        """Finish the open file (summary and footer) before going away.

        A second SIGINT or SIGTERM (bringup and a process-group signal both send one) must
        not interrupt the summary: they are ignored while the file is finished.
        """
        import signal
        import threading
        previous = None
        if threading.current_thread() is threading.main_thread():
            previous = {s: signal.signal(s, signal.SIG_IGN)
                        for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            if self.before_clock:
                self.get_logger().warning(
                    f'{len(self.before_clock)} messages received before any /clock were not '
                    'written: the recording clock never started (no /clock publisher?)')
            self._close()
        finally:
            for sig, handler in (previous or {}).items():
                signal.signal(sig, handler)
        super().destroy_node()


# At a stop, keep taking what DDS still holds for this long (wall time) before the file
# closes: a final result published just before the stop must reach the bag.
DRAIN_S = 0.3


def spin_then_drain(node, executor, keep_running) -> None:
    """Spin until asked to stop, then drain the queued messages for DRAIN_S."""
    import time

    from rclpy._rclpy_pybind11 import RCLError
    spin_executor(executor, keep_running)
    deadline = time.monotonic() + DRAIN_S
    try:
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
    except RCLError:
        pass                        # the context went away: nothing more to take


def main(args=None) -> None:
    """Entry point of the bag_recorder executable."""
    run_node(RecorderNode, args, spin=spin_then_drain, name='bag_recorder')


if __name__ == '__main__':
    main()
