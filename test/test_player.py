"""bag_player in this process: schedule, rate, window, filter, remap, QoS, pause and step."""

import time

import pytest
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from assembly_records.bag import BagError, BagWriter

pytestmark = pytest.mark.unit

RELIABLE = [{'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
             'durability': 'volatile'}]
LATCHED = [{'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
            'durability': 'transient_local'}]
N = 300                        # 0.3 s of 1 kHz joint states


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('player') / 'sample.mcap'
    writer = BagWriter(path)
    writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState', RELIABLE)
    writer.add_topic('/assembly/state', 'std_msgs/msg/String', LATCHED)
    writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock', RELIABLE)
    t0 = 5_000_000_000
    writer.write('/assembly/state', serialize_message(String(data='S1')), t0)
    for k in range(N):
        msg = JointState(name=['joint1'], position=[float(k)])
        writer.write('/joint_states', serialize_message(msg), t0 + k * 1_000_000)
        if k % 10 == 0:
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(t0 + k * 1_000_000, 10**9)
            writer.write('/clock', serialize_message(clock), t0 + k * 1_000_000)
    writer.close()
    return path


class Listener(Node):
    def __init__(self, topic='/joint_states') -> None:
        super().__init__('listener')
        self.positions, self.times, self.clock, self.states = [], [], [], []
        self.hook = None
        self.create_subscription(JointState, topic, self._on_joints, 1000)
        self.create_subscription(Clock, '/clock', self._on_clock, 1000)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(String, '/assembly/state', self._on_state, latched)

    def _on_joints(self, msg):
        self.positions.append(msg.position[0])
        self.times.append(time.monotonic())
        if self.hook is not None:
            self.hook()

    def _on_clock(self, msg):
        self.clock.append((time.monotonic(), msg.clock.sec * 10**9 + msg.clock.nanosec))

    def _on_state(self, msg):
        self.states.append(msg.data)


def play(bag, listener_topic='/joint_states', during=None, **params):
    """Play in this thread; the listener spins its own executor in another, as a separate
    process would (the player spins its executor only every 20 ms while playing)."""
    import threading
    from assembly_records.player_node import PlayerNode
    overrides = [Parameter('bag', value=str(bag)), Parameter('delay_s', value=0.5)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    player = PlayerNode(parameter_overrides=overrides)
    listener = Listener(listener_topic)
    executor, listening = EventsExecutor(), EventsExecutor()
    executor.add_node(player)
    listening.add_node(listener)
    stop = threading.Event()

    def listen():
        while not stop.is_set():
            listening.spin_once(timeout_sec=0.01)
    thread = threading.Thread(target=listen, daemon=True)
    thread.start()
    if during is not None:
        during(listener, player)
    start = time.monotonic()
    try:
        player.play(executor)
        end = time.monotonic()
        # Wait until the listener has every joint state the player published.
        deadline = time.monotonic() + 5.0
        while len(listener.positions) < player.published_by_topic.get('/joint_states', 0) \
                and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        return player, listener, end - start
    finally:
        stop.set()
        thread.join(timeout=5.0)
        executor.shutdown()
        listening.shutdown()
        player.destroy_node()
        listener.destroy_node()


def test_plays_every_message_in_order_on_time(ros, bag):
    player, listener, wall = play(bag)
    assert listener.positions == [float(k) for k in range(N)]
    assert listener.states == ['S1']
    assert wall >= 0.5 + 0.3                      # paced: delay, then 0.3 s of bag time
    assert player.published == N + 1 and len(player.lateness_ms) == N + 1
    stamps = [c for _, c in listener.clock]
    assert stamps == sorted(stamps) and stamps[0] >= 5_000_000_000
    assert len(stamps) >= 25                      # the player's /clock every 10 ms of bag time


def test_rate_window_filter_and_remap(ros, bag):
    player, listener, wall = play(bag, listener_topic='/replayed/joints', rate=0.5,
                                  start_offset_s=0.1, duration_s=0.1,
                                  topics=['/joint_states'],
                                  remap=['/joint_states:=/replayed/joints'])
    assert listener.positions[0] == 100.0 and listener.positions[-1] == 200.0
    assert len(listener.positions) == 101
    assert listener.states == []                  # filtered out
    # 0.1 s of bag time at rate 0.5 takes 0.2 s (at rate 1 it would take 0.1 s). Only
    # lower bounds: timing figures belong to the benchmark.
    assert wall >= 0.5 + 0.2


def test_loop_plays_the_bag_again(ros, bag):
    def during(listener, player):
        def stop_after_two_rounds():
            if len(listener.positions) >= 2 * N:
                player.loop = False                # end after the current round
        listener.hook = stop_after_two_rounds
    player, listener, _ = play(bag, during=during, loop=True, rate=4.0)
    assert len(listener.positions) >= 2 * N
    assert listener.positions[:N] == [float(k) for k in range(N)]
    assert listener.positions[N:2 * N] == [float(k) for k in range(N)]     # again


def test_pause_step_and_resume(ros, bag):
    calls = {}

    def during(listener, player):
        clients = {name: listener.create_client(Trigger, f'/bag_player/{name}')
                   for name in ('play_next', 'resume')}

        def script():
            count = len(listener.positions) + len(listener.states)
            if 'next' not in calls:
                calls['next'] = clients['play_next'].call_async(Trigger.Request())
                calls['before_resume'] = count
            elif 'stepped' not in calls and calls['next'].done():
                # The response and the message are separate entities: the message may be
                # taken after the response; paused, nothing else comes, so count next tick.
                calls['stepped'] = True
            elif 'resume' not in calls and 'stepped' in calls:
                calls['after_step'] = count
                calls['frozen_clock'] = list(listener.clock)
                calls['resume'] = clients['resume'].call_async(Trigger.Request())
        listener.create_timer(0.4, script)

    player, listener, _ = play(bag, during=during, start_paused=True)
    assert calls['before_resume'] == 0
    assert calls['after_step'] == 1               # play_next published one message
    assert len(listener.positions) == N
    frozen = [c for _, c in calls['frozen_clock']]
    assert len(set(frozen[-3:])) == 1             # /clock frozen while paused


def test_bad_bags_and_arguments_are_refused(ros, bag, tmp_path):
    from assembly_records.player_node import parse_remaps, PlayerNode
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(bag.read_bytes()[:2000])
    with pytest.raises(BagError, match='not a complete MCAP file.*bag recover'):
        PlayerNode(parameter_overrides=[Parameter('bag', value=str(cut))])
    with pytest.raises(BagError, match='topics not in'):
        PlayerNode(parameter_overrides=[Parameter('bag', value=str(bag)),
                                        Parameter('topics', value=['/nothing'])])
    with pytest.raises(ValueError, match="remap 'a=b' is not"):
        parse_remaps(['a=b'])
    with pytest.raises(BagError, match='needs the bag parameter'):
        PlayerNode()
