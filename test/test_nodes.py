"""Nodes with real rclpy in this process: invalid parameters are refused with a reason."""

import time

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter

pytestmark = pytest.mark.unit


@pytest.fixture
def node(ros, request):
    created = request.param()
    yield created
    created.destroy_node()


def sim():
    from adept_sim.sim_node import SimNode
    return SimNode()


def controller():
    from adept_nac.controller_node import ControllerNode
    return ControllerNode()


def sensor():
    from adept_sim.ft_sensor_node import FtSensorNode
    return FtSensorNode()


def refused(node, name, value):
    result = node.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful
    return result.reason


@pytest.mark.parametrize('node', [sim], indirect=True)
def test_unknown_clock_mode_is_refused(node):
    assert refused(node, 'clock_mode', 'warp') == \
        "clock_mode must be one of lockstep, realtime; got 'warp'"
    assert node.set_parameters([Parameter('clock_mode', value='realtime')])[0].successful


@pytest.mark.parametrize('node', [sim], indirect=True)
def test_a_step_offered_again_repeats_its_state_not_its_markers(node):
    import time
    from rclpy.experimental import EventsExecutor
    # No controller answers: adept_sim offers step 0 again every lockstep_timeout_s. A bag
    # recorded meanwhile had one /scene/markers per offer (93 markers for 82 periods).
    assert node.set_parameters([Parameter('lockstep_timeout_s', value=0.02)])[0].successful
    node.timeout_s = 0.02
    states, markers = [], []
    node.joint_pub.publish = states.append
    node.markers_pub.get_subscription_count = lambda: 1            # watched
    node.markers_pub.publish = markers.append
    node._publish_state()                                          # step 0, as at start-up
    executor = EventsExecutor()
    executor.add_node(node)
    stop_at = time.monotonic() + 0.5
    try:
        node.spin(executor, lambda: time.monotonic() < stop_at)
    finally:
        executor.remove_node(node)
    assert node.world.step_count == 0 and len(states) > 5
    assert len(markers) == 1


@pytest.mark.parametrize('node', [sim], indirect=True)
def test_a_second_simulator_in_the_domain_is_reported(node):
    import time
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock
    published = []
    node.diag_pub.publish = published.append          # read what the node would publish
    node._publish_diagnostics()
    assert published[-1].status[0].level != DiagnosticStatus.ERROR
    other = rclpy.create_node('other_simulator')
    try:
        other.create_publisher(Clock, '/clock', QoSProfile(depth=1))
        deadline = time.monotonic() + 10.0
        while node.count_publishers('/clock') < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        node._publish_diagnostics()
        status = published[-1].status[0]
        assert status.level == DiagnosticStatus.ERROR
        assert status.message == 'another simulator in this domain (2 /clock publishers)'
    finally:
        other.destroy_node()


@pytest.mark.parametrize('node', [controller], indirect=True)
def test_bad_gains_are_refused(node):
    assert refused(node, 'kp', [100.0, -1.0, 5.0, 1.0]) == 'kp must be positive'
    assert refused(node, 'kd', [1.0, 2.0]) == 'kd needs 4 values, got 2'
    assert refused(node, 'ki', [1.0, float('nan'), 1.0, 1.0]) == 'ki must be finite'
    assert refused(node, 'kd', [390.0, 160.0, 43000.0, 1.4]).startswith(
        'kp and kd make the joint servo diverge at 1 ms cycles')
    assert 'too high on joint2 (nac_kv 5000 above' in \
        refused(node, 'nac_kv', [390.0, 5000.0, 1700.0, 2.0])
    assert node.cycle.pending_gains is None and node.cycle.pending_admittance is None
    # ros2 param describe names the check.
    assert 'joint servo on the robot must converge' in \
        node.describe_parameter('kd').additional_constraints
    assert 'NAC model must converge' in node.describe_parameter('b_vir').additional_constraints
    assert refused(node, 'mode', 'magic') == \
        "unknown mode 'magic'; available: pd, nac, nac_original, ifc, raw"
    assert refused(node, 'raw_effort', [1.0, float('nan'), 0.0, 0.0]) == \
        'raw_effort must be finite'
    assert refused(node, 'raw_servo', [True, False]) == 'raw_servo needs 4 values, got 2'
    assert refused(node, 'raw_sine_frequency_hz', 80.0) == \
        'raw_sine_frequency_hz must be in [0, 50], got 80.0'
    assert node.set_parameters([Parameter('raw_effort', value=[1.0, 0.0, 0.0, 0.0])])[0] \
        .successful
    assert node.cycle.pending_raw.effort == (1.0, 0.0, 0.0, 0.0)
    assert node.set_parameters([Parameter('kp', value=[1.0, 2.0, 3.0, 4.0])])[0].successful
    pending = node.cycle.pending_gains
    assert pending is not None and list(pending.kp) == [1, 2, 3, 4]


@pytest.mark.parametrize('node', [sensor], indirect=True)
def test_bad_sensor_parameters_are_refused(node):
    assert refused(node, 'decoupling_matrix', [1.0] * 35) == \
        'decoupling matrix needs 36 values (6x6, row-major)'
    assert refused(node, 'noise_std', [-1.0] * 6) == \
        'noise_std needs 6 finite, non-negative values'
    # ros2 param set /ft_sensor noise_std "[.nan, ...]": refused, the old noise kept.
    assert 'finite' in refused(node, 'noise_std', [float('nan')] + [0.3] * 5)
    assert np.all(np.isfinite(node.processor.config.noise_std))
    singular = np.eye(6)
    singular[5, 5] = 0.0
    assert 'singular' in refused(node, 'decoupling_matrix', singular.ravel().tolist())


@pytest.mark.parametrize('node', [controller], indirect=True)
def test_admittance_gains_and_modes_are_validated_and_applied_between_cycles(node):
    assert refused(node, 'k_vir', [100.0, -1.0, 5.0, 1.0]) == 'k_vir must be positive definite'
    assert refused(node, 'b_vir', [1.0] * 3) == \
        'b_vir needs 4 (diagonal) or 16 (4x4) values, got 3'
    assert node.set_parameters([Parameter('mode', value='ifc')])[0].successful
    assert node.cycle.mode == 'nac' and node.cycle.pending_mode == 'ifc'   # at the next cycle
    assert node.set_parameters([Parameter('k_vir', value=[1000.0, 1000.0, 2000.0, 4.0])])[
        0].successful
    pending = node.cycle.pending_admittance
    assert pending is not None
    assert list(np.diag(pending.k_vir)) == [1000.0, 1000.0, 2000.0, 4.0]
    assert list(pending.max_model_speed) == [0.0] * 4          # the default: no cap
    assert refused(node, 'max_model_speed', [0.03, -0.03, 0.0, 0.0]) == \
        'max_model_speed must be >= 0.0'
    assert node.set_parameters([Parameter('max_model_speed', value=[0.03, 0.03, 0.0, 0.0])])[
        0].successful
    assert list(node.cycle.pending_admittance.max_model_speed) == [0.03, 0.03, 0.0, 0.0]
    # Gains the model cannot integrate at 1 ms are refused, nothing of the call applied.
    before = node.cycle.pending_admittance
    result = node.set_parameters_atomically([Parameter('mode', value='nac_original'),
                                             Parameter('b_vir', value=[150.0, 150.0, 372.0,
                                                                       20.0])])
    assert not result.successful and 'too high on yaw (b_vir 20 above 15.' in result.reason
    assert node.cycle.pending_admittance is before and node.cycle.pending_mode == 'ifc'
    assert list(node.get_parameter('b_vir').value) == [150.0, 150.0, 372.0, 0.4]


def joint_bytes(stamp_ns, q):
    from adept_common.robot import JOINT_NAMES
    from adept_common.ros.fast_cdr import joint_state_layout
    layout = joint_state_layout(JOINT_NAMES, position=4, velocity=4, effort=4)
    return layout.encode(stamp_ns, position=q, velocity=[0.0] * 4, effort=[0.0] * 4)


def wrench_bytes(stamp_ns, wrench, frame='base_link'):
    from adept_common.ros.fast_cdr import wrench_stamped_layout
    return wrench_stamped_layout(frame).encode(stamp_ns, wrench=wrench)


@pytest.mark.parametrize('node', [controller], indirect=True)
def test_safe_hold_until_the_sensor_is_tared_and_when_it_goes_stale(node):
    q = [0.3, 1.5707963, -0.1, 0.2]
    node._on_wrench(wrench_bytes(0, [0.0] * 6, frame='untared'))
    node._on_joints(joint_bytes(0, q))
    assert node.cycle.safe_hold                        # untared: model frozen at the robot
    np.testing.assert_allclose(node.cycle.admittance.theta, q)
    node._on_wrench(wrench_bytes(1_000_000, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    node._on_joints(joint_bytes(1_000_000, q))
    assert not node.cycle.safe_hold
    node._on_wrench(wrench_bytes(2_000_000, [float('nan')] * 6))
    assert node.rejected == 1 and list(node.last_wrench) == [1.0, 0.0, 0.0, 0.0]   # held
    node._on_joints(joint_bytes(30_000_000, q))        # no wrench for 28 ms of sim time
    assert node.cycle.safe_hold and node.cycle.stale_cycles == 1


@pytest.mark.parametrize('node', [controller], indirect=True)
def test_diagnostic_streams_go_only_to_matched_subscribers(node):
    import time
    from sensor_msgs.msg import JointState
    from adept_common.ros.qos import LOCKSTEP_QOS
    published = []
    node.state_pub.publish = lambda data: published.append(data)
    node.cmd_pub.publish = lambda data: None
    q = [0.3, 1.5707963, -0.1, 0.2]

    def cycle(k):
        node._on_wrench(wrench_bytes(k * 1_000_000, [0.0] * 6))
        node._on_joints(joint_bytes(k * 1_000_000, q))
    cycle(0)
    cycle(1)
    assert published == [] and node.cycle.cycles >= 2     # cycles ran, nobody listened
    listener = rclpy.create_node('state_listener')
    try:
        listener.create_subscription(JointState, '/nac/state', lambda m: None, LOCKSTEP_QOS)
        deadline = time.monotonic() + 5.0
        while not node.state_pub.get_subscription_count() and time.monotonic() < deadline:
            time.sleep(0.02)
        cycle(2)
        assert len(published) == 1
    finally:
        listener.destroy_node()


@pytest.mark.parametrize('node', [controller], indirect=True)
def test_force_command_nan_releases_an_axis_and_inf_is_refused(node):
    from geometry_msgs.msg import WrenchStamped
    nan = float('nan')
    msg = WrenchStamped()
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = nan, nan, -20.0
    msg.wrench.torque.z = nan
    node._on_force_command(msg)
    track = node.cycle.track
    track.hold(np.zeros(4), 0)
    override = track.at(0)[2]               # stamp 0: in effect at once
    assert list(override.selection) == [False, False, True, False]
    assert override.wrench[2] == -20.0
    msg.wrench.force.z = float('inf')
    node._on_force_command(msg)
    assert node.rejected == 1 and track.at(1)[2].wrench[2] == -20.0


@pytest.mark.parametrize('node', [controller], indirect=True)
def test_non_finite_joint_state_holds_the_last_valid_one(node):
    q = [0.3, 1.5707963, -0.1, 0.2]
    node._on_joints(joint_bytes(0, q))
    node._on_joints(joint_bytes(1_000_000, [0.3, float('nan'), -0.1, 0.2]))
    assert node.rejected == 1
    np.testing.assert_allclose(node.last_joints['position'], q)


def supervisor():
    from assembly_supervisor.supervisor_node import SupervisorNode
    return SupervisorNode()


@pytest.mark.parametrize('node', [supervisor], indirect=True)
def test_supervisor_refuses_bad_automaton_parameters(node):
    assert refused(node, 'peg_in_hole.strategy', 'luck') == \
        "strategy must be one of thesis, improved; got 'luck'"
    assert refused(node, 'peg_in_hole.search_force_n', -5.0) == \
        'search_force_n must be a positive number, got -5.0'
    assert 'contact_force_n must not exceed move_force_n' in \
        refused(node, 'peg_in_hole.contact_force_n', 50.0)
    assert node.set_parameters([Parameter('peg_in_hole.strategy',
                                          value='improved')])[0].successful


@pytest.mark.parametrize('node', [supervisor], indirect=True)
def test_supervisor_refuses_to_start_without_a_ready_graph(node):
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    from adept_sim.fixtures.peg_in_hole import peg_in_hole_task
    response = node._on_start('peg_in_hole', Trigger.Request(), Trigger.Response())
    assert not response.success
    assert 'adept_sim reports no fixture, not peg_in_hole' in response.message
    node._on_task(String(data=peg_in_hole_task(2, layers=2).to_json()))
    response = node._on_start('peg_in_hole', Trigger.Request(), Trigger.Response())
    assert 'no joint states and wrench of the same step lately' in response.message
    response = node._on_abort(Trigger.Request(), Trigger.Response())
    assert not response.success and response.message == 'no assembly is running'


def test_supervisor_refuses_a_start_nac_controller_would_not_hear(ros):
    from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    from adept_sim.fixtures.peg_in_hole import peg_in_hole_task
    from assembly_supervisor.supervisor_node import SupervisorNode
    supervisor = SupervisorNode(cli_args=['--ros-args', '-r',
                                          '/nac/attractor_velocity:=/elsewhere'])
    controller = rclpy.create_node('nac_controller')        # reads two of the three
    other = rclpy.create_node('not_the_controller')           # reads the third
    executor = SingleThreadedExecutor()
    try:
        controller.create_subscription(PoseStamped, '/nac/attractor', lambda m: None, 10)
        controller.create_subscription(TwistStamped, '/nac/attractor_velocity',
                                       lambda m: None, 10)
        other.create_subscription(WrenchStamped, '/nac/force_command', lambda m: None, 10)
        for each in (supervisor, controller, other):
            executor.add_node(each)
        supervisor._on_task(String(data=peg_in_hole_task(2, layers=2).to_json()))
        supervisor._on_mode(String(data='nac'))
        supervisor.core.sensor_tared = True
        supervisor.core.step(0, np.zeros(4), np.zeros(4), 100.0)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            supervisor._check_controller()
            if supervisor.core.controller_alive and len(
                    supervisor.core.controller_unsubscribed) == 2 \
                    and supervisor.count_subscribers('/nac/force_command') == 1:
                break
        assert supervisor.core.controller_unsubscribed == ('/elsewhere', '/nac/force_command')
        supervisor.core.last_sense_wall = time.monotonic()
        response = supervisor._on_start('peg_in_hole', Trigger.Request(), Trigger.Response())
        assert not response.success
        assert 'nac_controller does not subscribe /elsewhere, /nac/force_command' in \
            response.message
        controller.create_subscription(TwistStamped, '/elsewhere', lambda m: None, 10)
        controller.create_subscription(WrenchStamped, '/nac/force_command', lambda m: None, 10)
        deadline = time.monotonic() + 10.0
        while supervisor.core.controller_unsubscribed and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            supervisor._check_controller()
        assert supervisor.core.controller_unsubscribed == ()
        assert 'does not subscribe' not in supervisor.core.not_ready('peg_in_hole',
                                                                     time.monotonic())
    finally:
        executor.shutdown()
        for each in (supervisor, controller, other):
            each.destroy_node()


@pytest.mark.parametrize('node', [sim], indirect=True)
def test_sim_refuses_bad_task_variants(node):
    from adept_common import registry
    assert refused(node, 'task', 'jigsaw') == \
        f"task must be '' or one of {', '.join(registry.names())}; got 'jigsaw'"
    assert node.set_parameters([Parameter('task', value='peg_in_hole')])[0].successful
    assert 'does not fit' in refused(node, 'peg_in_hole.hole_diameters', [0.04])
    assert 'peg_in_hole.layers out of range' in refused(node, 'peg_in_hole.layers', 7)
    assert 'leaves the layer' in refused(node, 'peg_in_hole.hole_offsets', [0.045, 0.0] * 6)
    assert 'draw must be one of' in refused(node, 'peg_in_hole.draw', 'random')
    assert node.set_parameters([Parameter('peg_in_hole.layers', value=3)])[0].successful
    response = node._on_reset(*node_reset_args())
    assert response.success and 'fixture peg_in_hole seed 0 rebuilt' in response.message
    assert len(node.fixture.layers) == 3


@pytest.mark.parametrize('node', [sim], indirect=True)
def test_sim_motor_power_service_switches_the_amplifiers_and_a_reset_restores_them(node):
    from std_srvs.srv import SetBool
    response = node._on_motor_power(SetBool.Request(data=False), SetBool.Response())
    assert response.success and response.message == 'motor power off'
    assert not node.world.powered
    node.world.step(np.array([10.0, 10.0, 60.0, 1.0]))
    assert np.all(node.world.last_output == 0.0) and not node.world.braked
    assert node._on_reset(*node_reset_args()).success
    assert node.world.powered
    node.world.step(np.array([10.0, 10.0, 60.0, 1.0]))
    assert node.world.last_output[2] > 0.0


def node_reset_args():
    from std_srvs.srv import Trigger
    return Trigger.Request(), Trigger.Response()


@pytest.mark.parametrize('node', [supervisor], indirect=True)
def test_supervisor_health_reports_the_watchdog_state_and_a_tripped_breakaway(node):
    from std_msgs.msg import String

    from adept_sim.fixtures.peg_in_hole import peg_in_hole_task
    reports = []
    node.diag_pub = type('Capture', (), {'publish': lambda self, msg: reports.append(msg)})()
    node._on_task(String(data=peg_in_hole_task(2, layers=2).to_json()))
    node._on_breakaway(String(data='{"tripped": true, "cause": "tangential force 300 N"}'))
    node._publish_diagnostics()
    status = reports[-1].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == DiagnosticStatus.WARN and 'break-away tripped' in status.message
    assert values['breakaway'] == 'tangential force 300 N'
    assert values['joints_age_s'] == 'never' and values['wrench_age_s'] == 'never'
    assert 'break-away device has tripped' in values['start_refused_because']
    node._on_breakaway(String(data='{"tripped": false}'))
    node._on_breakaway(String(data='not json'))            # refused, logged, state kept
    node._publish_diagnostics()
    values = {kv.key: kv.value for kv in reports[-1].status[0].values}
    assert values['breakaway'] == 'engaged'


def test_guard_clock_drops_negative_clock_stamps_and_leaves_raw_subscriptions_alone(ros):
    # Found by fuzzing: rclpy's time source raises on a negative /clock stamp, which ended
    # every node on sim time. A recorder's raw /clock subscription must still get bytes.
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from adept_common.ros.node import guard_clock
    node = Node('guard_clock_test',
                parameter_overrides=[Parameter('use_sim_time', value=True)])
    try:
        raw_seen = []
        node.create_subscription(Clock, '/clock', raw_seen.append, 10, raw=True)
        guard_clock(node)
        typed = [s for s in node.subscriptions if s.topic_name == '/clock' and not s.raw]
        raw = [s for s in node.subscriptions if s.topic_name == '/clock' and s.raw]
        assert len(typed) == 1 and len(raw) == 1
        bad = Clock()
        bad.clock.sec = -5
        typed[0].callback(bad)                       # dropped, counted, no exception
        assert node.refused_clock_messages == 1
        good = Clock()
        good.clock.sec = 7
        typed[0].callback(good)
        assert node.get_clock().now().nanoseconds == 7 * 10**9
        raw[0].callback(b'\x00\x01\x00\x00')         # bytes pass untouched
        assert raw_seen == [b'\x00\x01\x00\x00']
    finally:
        node.destroy_node()
