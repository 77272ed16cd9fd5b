"""bag_player: replay a rosbag2-layout MCAP file by log_time.

Rate, loop, start offset, duration, topic filter and remapping; /clock from bag time (scaled
by the rate, frozen while paused; the recorded /clock is then not replayed); each topic with
the QoS it was recorded with (latched topics transient local). Services ~/pause, ~/resume,
~/play_next. Messages are published as the recorded CDR bytes (no deserialization), paced by
a deadline loop; the MCAP reader decompresses the small chunks as playback reaches them.
A bag that cannot be read stops the player with the reason (for a truncated file: use
`bag recover`).
"""

import gc
import queue
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import rclpy
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from adept_common.ros.node import (describe, diagnostic_status, init_quietly,
                                   publish_diagnostics, wall_timer)
from adept_common.timebase import NANOSECONDS as NS
from assembly_records.bag import (bag_info, BagError, message_class, parse_qos_metadata,
                                  read_messages)
from assembly_records.schedule import PlaybackSchedule

SERVE_PERIOD_S = 0.02       # serve services (spin the executor) this often while playing
READ_AHEAD_MESSAGES = 20000  # decoded messages kept ahead of playback (a few chunks)
GIL_SWITCH_S = 0.0005       # the read-ahead thread yields the GIL this often
REPLAY_DEPTH = 1000         # publisher queue of the volatile topics
IDLE_COLLECT_S = 0.003      # collect garbage when the next message is this far away


def parse_remaps(entries: list) -> dict:
    """Return {from: to} of 'from:=to' entries; ValueError on a malformed one."""
    remaps = {}
    for entry in entries:
        source, sep, target = entry.partition(':=')
        if not sep or not source.startswith('/') or not target.startswith('/'):
            raise ValueError(f"remap '{entry}' is not '/from:=/to'")
        remaps[source] = target
    return remaps


def qos_of(profiles: list) -> QoSProfile:
    """Return the QoS to replay with, from the recorded offered profiles.

    Reliability and durability as recorded; latched topics keep their depth (what a late
    subscriber gets), the others get a deep queue: replayed faster than recorded, a depth of
    10 would drop messages for a subscriber that is a moment late.
    """
    if not profiles:
        return QoSProfile(depth=REPLAY_DEPTH)
    p = profiles[0]
    latched = p.get('durability') == 'transient_local'
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(1, int(p.get('depth', 1))) if latched else REPLAY_DEPTH,
        reliability=ReliabilityPolicy.BEST_EFFORT if p.get('reliability') == 'best_effort'
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class PlayerNode(Node):
    """Publishes a bag's messages on their recorded schedule."""

    def __init__(self, keep_running=rclpy.ok, **kwargs) -> None:
        super().__init__('bag_player', **kwargs)
        self.keep_running = keep_running
        p = self.declare_parameter
        p('bag', Parameter.Type.STRING, describe('the MCAP file to play', read_only=True))
        p('rate', 1.0, describe('playback speed factor', read_only=True, low=0.01, high=100.0))
        p('loop', False, describe('start again at the end', read_only=True))
        p('start_offset_s', 0.0, describe('skip this much bag time at the start',
                                          read_only=True, low=0.0, high=1e9))
        p('duration_s', 0.0, describe('play this much bag time (0: to the end)',
                                      read_only=True, low=0.0, high=1e9))
        p('topics', Parameter.Type.STRING_ARRAY, describe('topics to play; unset: all',
                                                          read_only=True))
        p('remap', Parameter.Type.STRING_ARRAY, describe("'/from:=/to' entries",
                                                         read_only=True))
        p('clock', True, describe('publish /clock from bag time', read_only=True))
        p('clock_period_s', 0.01, describe('bag-time period of /clock', read_only=True,
                                           low=0.0001, high=1.0))
        p('start_paused', False, describe('wait for ~/resume or ~/play_next', read_only=True))
        p('delay_s', 0.5, describe('wall time to wait before playing (discovery)',
                                   read_only=True, low=0.0, high=60.0))
        try:
            self.path = self.get_parameter('bag').value
        except ParameterUninitializedException:
            raise BagError('bag_player needs the bag parameter: -p bag:=FILE.mcap') from None
        self.info = bag_info(self.path)              # BagError on an unreadable file
        self.rate = self.get_parameter('rate').value
        self.loop = self.get_parameter('loop').value
        self.clock_on = self.get_parameter('clock').value
        self.clock_period_ns = int(self.get_parameter('clock_period_s').value * NS)
        self.remaps = parse_remaps(self._array('remap'))
        wanted = set(self._array('topics'))
        unknown = sorted(wanted - set(self.info['topics']))
        if unknown:
            raise BagError(f"topics not in {self.path}: {', '.join(unknown)}")
        self.topics = [t for t in self.info['topics'] if not wanted or t in wanted]
        if self.clock_on and '/clock' in self.topics:
            self.topics.remove('/clock')             # the player's own /clock replaces it
        self.start_ns = self.info['start_ns'] + int(
            self.get_parameter('start_offset_s').value * NS)
        duration = self.get_parameter('duration_s').value
        self.end_ns = self.start_ns + int(duration * NS) if duration > 0 else None
        self.publishers_ = {}
        qos_by_topic = self._recorded_qos()
        for topic in self.topics:
            cls = message_class(self.info['topics'][topic]['type'])
            self.publishers_[topic] = self.create_publisher(
                cls, self.remaps.get(topic, topic), qos_of(qos_by_topic.get(topic, [])))
        self.clock_pub = self.create_publisher(Clock, '/clock', 10) if self.clock_on else None
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.paused = self.get_parameter('start_paused').value
        self.step_requested = False
        for name, callback in (('pause', self._on_pause), ('resume', self._on_resume),
                               ('play_next', self._on_play_next)):
            self.create_service(Trigger, f'~/{name}', callback)
        wall_timer(self, 1.0, self._publish_diagnostics)
        self.published = 0
        self.published_by_topic = {topic: 0 for topic in self.topics}
        self.lateness_ms = []
        self.bag_now_ns = self.start_ns
        self.done = False

    def _array(self, name: str) -> list:
        try:
            return list(self.get_parameter(name).value or [])
        except ParameterUninitializedException:
            return []

    def _recorded_qos(self) -> dict:
        from mcap.reader import make_reader
        with open(self.path, 'rb') as f:
            summary = make_reader(f).get_summary()
        return {c.topic: parse_qos_metadata(c.metadata.get('offered_qos_profiles', ''))
                for c in summary.channels.values()}

    # --- services ----------------------------------------------------------------------
    def _on_pause(self, request, response):
        response.success, response.message = not self.paused, 'paused' if not self.paused \
            else 'already paused'
        self.paused = True
        return response

    def _on_resume(self, request, response):
        response.success, response.message = self.paused, 'resumed' if self.paused \
            else 'not paused'
        self.paused = False
        return response

    def _on_play_next(self, request, response):
        response.success = self.paused and not self.done
        response.message = 'publishing the next message' if response.success else \
            'play_next needs a paused player with messages left'
        self.step_requested = response.success
        return response

    # --- playback ------------------------------------------------------------------------
    def _publish_clock(self, bag_ns: int) -> None:
        if self.clock_pub is not None:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), NS)
            self.clock_pub.publish(msg)

    def play(self, executor) -> None:
        """Play (and loop) until done or shutdown; services are served meanwhile.

        The cyclic garbage collector is paused while playing (its full passes stalled the
        schedule by 10-20 ms) and run when the schedule leaves time (see _idle).
        """
        wait_until = time.monotonic() + self.get_parameter('delay_s').value
        while self.keep_running() and time.monotonic() < wait_until:
            executor.spin_once(timeout_sec=0.01)
        gc.collect()
        gc.freeze()
        gc.disable()
        try:
            while self.keep_running():
                self._play_once(executor)
                if not self.loop or not self.keep_running():
                    break
        finally:
            gc.enable()
            gc.unfreeze()
        self.done = True
        self.get_logger().info(self.summary())

    def _read_ahead(self):
        """Yield the bag's messages, decoded by a thread a few chunks ahead of playback.

        Parsing one 64 KiB chunk takes ~5 ms of Python here: done inline it stalls the
        schedule at every chunk; in a thread (with a short GIL switch interval) it does not.
        """
        done = object()
        ahead = queue.Queue(maxsize=READ_AHEAD_MESSAGES)
        stop = threading.Event()

        def produce():
            try:
                for message in read_messages(self.path, topics=self.topics,
                                             start_ns=self.start_ns, end_ns=self.end_ns):
                    while not stop.is_set():
                        try:
                            ahead.put(message, timeout=0.1)
                            break
                        except queue.Full:
                            continue
                    if stop.is_set():
                        return
            except BagError as error:                    # surfaces in the player
                ahead.put(error)
            ahead.put(done)

        thread = threading.Thread(target=produce, name='bag_read_ahead', daemon=True)
        thread.start()
        try:
            while True:
                item = ahead.get()
                if item is done:
                    return
                if isinstance(item, BagError):
                    raise item
                yield item
        finally:
            stop.set()
            thread.join(timeout=1.0)

    def _play_once(self, executor) -> None:
        messages = self._read_ahead()
        schedule = PlaybackSchedule(rate=self.rate, bag0_ns=self.start_ns,
                                    wall0=time.monotonic(),
                                    clock_period_ns=self.clock_period_ns)
        last_spin = last_collect = time.monotonic()
        for message in messages:
            log_ns = message.log_time_ns
            target = schedule.due(log_ns)
            while self.keep_running():
                if self.paused:
                    if self.step_requested:
                        self.step_requested = False
                        schedule.rebase(log_ns, time.monotonic())
                        target = schedule.due(log_ns)
                        break
                    paused_at = time.monotonic()
                    executor.spin_once(timeout_sec=0.05)
                    schedule.hold(time.monotonic() - paused_at)   # the schedule waits too
                    target = schedule.due(log_ns)
                    self._publish_clock(self.bag_now_ns)          # frozen
                    continue
                remaining = target - time.monotonic()
                if remaining <= 0.0:
                    break
                if self.clock_on and schedule.next_clock_ns < log_ns:
                    ticks = schedule.clocks_until(log_ns - 1, time.monotonic())
                    if ticks:
                        for stamp in ticks:
                            self._publish_clock(stamp)
                        continue
                    remaining = min(remaining, schedule.next_clock_due() - time.monotonic())
                # EventsExecutor.spin_once costs ~0.1 ms and can overshoot its timeout by
                # milliseconds: wait with sleep, serve services every SERVE_PERIOD_S.
                if time.monotonic() - last_spin > SERVE_PERIOD_S:
                    executor.spin_once(timeout_sec=0.0)
                    last_spin = time.monotonic()
                elif remaining > IDLE_COLLECT_S and time.monotonic() - last_collect > 1.0:
                    gc.collect(1)                     # young objects, while there is time
                    last_collect = time.monotonic()
                else:
                    time.sleep(max(0.0, min(remaining, 0.001)))
            if not self.keep_running():
                return
            if self.clock_on:
                for stamp in schedule.clocks_until(log_ns):
                    self._publish_clock(stamp)
            self.publishers_[message.topic].publish(message.data)
            self.lateness_ms.append((time.monotonic() - target) * 1e3)
            self.published += 1
            self.published_by_topic[message.topic] += 1
            self.bag_now_ns = log_ns
            if time.monotonic() - last_spin > SERVE_PERIOD_S:     # a busy stretch
                executor.spin_once(timeout_sec=0.0)
                last_spin = time.monotonic()

    def lateness(self) -> dict:
        """Return publishing lateness against the schedule (ms): median, p99, max."""
        if not self.lateness_ms:
            return {'median_ms': 0.0, 'p99_ms': 0.0, 'max_ms': 0.0}
        values = np.array(self.lateness_ms)
        return {'median_ms': round(float(np.median(values)), 3),
                'p99_ms': round(float(np.percentile(values, 99)), 3),
                'max_ms': round(float(values.max()), 3)}

    def summary(self) -> str:
        """Return one line on what was played."""
        late = self.lateness()
        return (f'played {self.published} messages of {self.path} at rate {self.rate:g}; '
                f"lateness median {late['median_ms']} ms, p99 {late['p99_ms']} ms, "
                f"max {late['max_ms']} ms")

    def _publish_diagnostics(self) -> None:
        values = dict(self.lateness(), published=self.published, paused=self.paused,
                      bag=self.path, bag_time_s=round(self.bag_now_ns / NS, 3))
        publish_diagnostics(self, self.diag_pub, diagnostic_status(
            self, level=DiagnosticStatus.OK, message='paused' if self.paused else 'playing',
            values=values))


def main(args=None) -> None:
    """Entry point of the bag_player executable."""
    from rclpy.experimental import EventsExecutor
    sys.setswitchinterval(GIL_SWITCH_S)
    try:
        stop = init_quietly(args)
    except Exception as error:                     # noqa: B902 - bad arguments: one line
        print(f'bag_player: {error}', file=sys.stderr, flush=True)
        sys.exit(1)
    node = None
    code = 0
    try:
        node = PlayerNode(keep_running=stop.running)
        executor = EventsExecutor()
        executor.add_node(node)
        node.play(executor)
    except (BagError, ValueError) as error:
        print(f'bag_player: {error}', file=sys.stderr, flush=True)
        code = 1
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(code)


if __name__ == '__main__':
    main()
