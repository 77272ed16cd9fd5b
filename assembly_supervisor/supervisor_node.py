"""assembly_supervisor: the hybrid automata as a ROS 2 node (thesis ch. 5).

A thin adapter over assembly_supervisor.runner.SupervisorCore. For every registered assembly
(adept_common.registry) it declares the `<name>.*` parameters (validated on set, applied to
the next assembly) and the service /assembly/start_<name>; /assembly/abort stops the running
one. A start sets nac_controller's mode (its `mode` parameter) and the RCC
(/adept_sim/rcc_lock) as `<name>.controller` and `<name>.rcc` ask, then ticks the automaton
once per control cycle on the sensed state of that step (/joint_states and
/ft_sensor/wrench with the same stamp) and sends the attractor, its velocity and the force
override stamped command_lead_s ahead, only when they change. Publishes /assembly/state
(latched), /assembly/events (one JSON object per transition) and /assembly/result (latched
JSON, the same shape for every assembly).
"""

import json
import os
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
import numpy as np
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String
from std_srvs.srv import SetBool, Trigger

from adept_common import registry
from adept_common.frames import BASE_FRAME, UNTARED_FRAME
from adept_common.params import ParamError
from adept_common.resources import resolve
from adept_common.robot import JOINT_NAMES, RobotModel
from adept_common.ros.fast_cdr import joint_state_layout, wrench_stamped_layout
from adept_common.ros.intra_process import lockstep_subscription
from adept_common.ros.messages import decode_wrench, parse_joint_state, set_header, set_yaw
from adept_common.ros.node import (accept, allow_stop_time, describe, diagnostic_status,
                                   publish_diagnostics, refuse, run_node, STOP_GIVE_UP_S,
                                   STOP_REASON_ENV, wall_timer)
from adept_common.ros.params import declare_param_set, param_set_values
from adept_common.ros.qos import LATCHED_QOS
from adept_common.small_vectors import finite_array
from adept_common.stamp_sync import StampSync
from adept_common.timebase import seconds_to_ns
from assembly_supervisor.runner import CONTROLLER_SILENT_S, SupervisorCore
from assembly_supervisor.spec import task_from_json

CONTROLLER_NODE = 'nac_controller'
FINAL_RESULT_ACK_S = 4.0             # above Fast DDS' 3 s heartbeat period
# A stop gives up (every thread's stack, exit 1) STOP_GIVE_UP_S after the signal, or this
# long after the final result's acknowledgement wait begins: within bringup's 5 s grace.
STOP_AFTER_ACK_WAIT_S = FINAL_RESULT_ACK_S + 0.8


class SupervisorNode(Node):
    """Runs one registered assembly at a time on request."""

    def __init__(self, *, intra_process=None, **kwargs) -> None:
        super().__init__('assembly_supervisor', **kwargs)
        p = self.declare_parameter
        p('command_lead_s', 0.005, describe('commands take effect this far ahead of the step '
                                            'they answer (sim time)', low=0.0, high=0.1))
        p('urdf_file', 'urdf/adept_one.urdf', describe('robot description', read_only=True))
        p('diagnostics_period_s', 1.0, describe('wall period of /diagnostics',
                                                read_only=True, low=0.05, high=60.0))
        self.assemblies = {name: registry.assembly(name) for name in registry.names()}
        for name, spec in self.assemblies.items():
            declare_param_set(self, f'{name}.', spec.params,
                              context=f'{name} (applies to the next assembly)')
            self._params(name, {})                    # a bad parameter file fails here
        self.model = RobotModel.from_file(resolve(self.get_parameter('urdf_file').value))
        self.core = SupervisorCore(
            lead_ns=seconds_to_ns(self.get_parameter('command_lead_s').value))
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.state_pub = self.create_publisher(String, '/assembly/state', LATCHED_QOS)
        self.events_pub = self.create_publisher(String, '/assembly/events', 100)
        self.result_pub = self.create_publisher(String, '/assembly/result', LATCHED_QOS)
        self.attractor_pub = self.create_publisher(PoseStamped, '/nac/attractor', 10)
        self.velocity_pub = self.create_publisher(TwistStamped, '/nac/attractor_velocity', 10)
        self.force_pub = self.create_publisher(WrenchStamped, '/nac/force_command', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.enable_client = self.create_client(SetBool, '/nac/enable')
        self.gripper_client = self.create_client(SetBool, '/adept_sim/gripper')
        self.rcc_client = self.create_client(SetBool, '/adept_sim/rcc_lock')
        self.mode_client = self.create_client(SetParametersAtomically,
                                              f'/{CONTROLLER_NODE}/set_parameters_atomically')
        self.joint_layout = joint_state_layout(JOINT_NAMES, position=4, velocity=4, effort=4)
        self.wrench_layouts = {BASE_FRAME: wrench_stamped_layout(BASE_FRAME)}
        self.sync = StampSync(('joints', 'wrench'), self._on_step)
        lockstep_subscription(self, JointState, '/joint_states', self._on_joints, intra_process)
        lockstep_subscription(self, WrenchStamped, '/ft_sensor/wrench', self._on_wrench,
                              intra_process)
        self.create_subscription(String, '/scene/task', self._on_task, LATCHED_QOS)
        self.create_subscription(String, '/nac/mode', self._on_mode, LATCHED_QOS)
        self.controller_heartbeat = None
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)
        self.create_subscription(String, '/adept_sim/breakaway', self._on_breakaway,
                                 LATCHED_QOS)
        self.create_subscription(Bool, '/adept_sim/gripper_closed', self._on_gripper_state,
                                 LATCHED_QOS)
        for name in self.assemblies:
            self.create_service(Trigger, f'/assembly/start_{name}',
                                lambda request, response, name=name:
                                self._on_start(name, request, response))
        self.create_service(Trigger, '/assembly/abort', self._on_abort)
        wall_timer(self, self.get_parameter('diagnostics_period_s').value,
                   self._publish_diagnostics)
        wall_timer(self, 0.5, self._watchdog)
        self.state_pub.publish(String(data=self.core.state_name))

    # --- parameters --------------------------------------------------------------------
    def _params(self, name: str, overrides: dict):
        values = param_set_values(self, f'{name}.', self.assemblies[name].params, overrides)
        return self.assemblies[name].create_params(**values)

    def _on_set_parameters(self, params):
        overrides = {p.name: p.value for p in params}
        for name in self.assemblies:
            if any(key.startswith(f'{name}.') for key in overrides):
                try:
                    self._params(name, overrides)
                except ParamError as error:
                    return refuse(str(error))
        if 'command_lead_s' in overrides:
            self.core.throttle.lead_ns = seconds_to_ns(overrides['command_lead_s'])
        return accept()

    # --- inputs ------------------------------------------------------------------------
    def _on_task(self, msg: String) -> None:
        try:
            self.core.task = task_from_json(msg.data)
        except (ValueError, registry.RegistryError) as error:
            self.get_logger().error(f'/scene/task: {error}')
            self.core.task = None

    def _on_mode(self, msg: String) -> None:
        self.core.controller_mode = msg.data

    def _on_joints(self, data: bytes) -> None:
        self.core.arrived('joints', time.monotonic())
        parsed = parse_joint_state(self.joint_layout, data, ('position',))
        if parsed is not None:
            self.sync.put('joints', parsed[0], parsed[1]['position'])

    def _on_wrench(self, data: bytes) -> None:
        self.core.arrived('wrench', time.monotonic())
        decoded = decode_wrench(self.wrench_layouts, data)
        if decoded is None:
            return
        stamp_ns, wrench, frame = decoded
        self.core.sensor_tared = frame != UNTARED_FRAME
        if finite_array(wrench):
            self.sync.put('wrench', stamp_ns, wrench)

    # --- services ----------------------------------------------------------------------
    def _on_start(self, name: str, request, response):
        self._check_controller()
        reason = self.core.not_ready(name, time.monotonic())
        params = None
        if not reason:
            try:
                params = self._params(name, {})
            except ParamError as error:
                reason = f'{name}: {error}'

        response.success = not reason
        if reason:
            response.message = f'refused: {reason}'
            self.get_logger().warning(response.message)
            return response
        spec = self.assemblies[name]
        run = spec.run(self.core.task, params)
        self._act(self.core.request_start(run, params, time.monotonic(),
                                          settings=spec.controller_settings(params)))
        strategy = getattr(params, 'strategy', '')
        details = self.core.task.describe()
        response.message = (f'{name} started: seed {self.core.task.seed}'
                            + (f', {details}' if details else '')
                            + (f', strategy {strategy}' if strategy else '')
                            + f', controller {params.controller}, RCC {params.rcc}')
        self.get_logger().info(response.message)
        return response

    def _on_abort(self, request, response):
        if not self.core.running:
            response.success = False
            response.message = 'no assembly is running'
            return response
        self._act(self.core.abort('aborted on request (/assembly/abort)'))
        response.success = True
        response.message = 'aborted'
        return response

    def _call(self, client, value: bool, done=None) -> None:
        if not client.service_is_ready():
            self.get_logger().error(f'{client.srv_name} is not available')
            if done is not None:
                done(False, f'{client.srv_name} is not available')
            return
        future = client.call_async(SetBool.Request(data=bool(value)))
        if done is not None:
            future.add_done_callback(lambda f: done(f.result() is not None
                                                    and f.result().success,
                                                    f.result().message if f.result() else ''))

    def _configure_controller(self, mode: str, settings: dict) -> None:
        """Set nac_controller's mode and gains in one atomic call (its own validation)."""
        if not self.mode_client.service_is_ready():
            self._act(self.core.configured('controller', False,
                                           f'/{CONTROLLER_NODE}/set_parameters_atomically is '
                                           'not available'))
            return
        parameters = [ParameterMsg(name='mode', value=ParameterValue(
            type=ParameterType.PARAMETER_STRING, string_value=mode))]
        for name, value in settings.items():
            parameters.append(ParameterMsg(name=name, value=ParameterValue(
                type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                double_array_value=[float(v) for v in value])))
        future = self.mode_client.call_async(SetParametersAtomically.Request(
            parameters=parameters))

        def done(f):
            result = f.result()
            ok = result is not None and result.result.successful
            self._act(self.core.configured('controller', ok,
                                           result.result.reason if result else 'no answer'))
        future.add_done_callback(done)

    # --- the control cycle -------------------------------------------------------------
    def _on_step(self, stamp_ns: int, inputs: dict) -> None:
        if not self.core.ticking:            # no assembly: no kinematics, the time kept
            self._act(self.core.step(stamp_ns, None, None, time.monotonic()))
            return
        pose = self.model.forward_kinematics(inputs['joints'])
        wrench = np.asarray(inputs['wrench'], float)
        self._act(self.core.step(stamp_ns, pose, wrench[[0, 1, 2, 5]], time.monotonic(),
                                 tilt=self.model.tool_tilt(wrench)))

    def _act(self, actions) -> None:
        """Carry out what the core decided: configure, publish, send, call, log."""
        if actions.configure is not None:
            self._configure_controller(actions.configure['mode'],
                                       actions.configure['settings'])
            self._call(self.rcc_client, actions.configure['rcc_locked'],
                       done=lambda ok, message: self._act(self.core.configured('rcc', ok,
                                                                               message)))
        # A start result opens a per-assembly recording, an end result closes it: the
        # transitions go in between.
        starts = [r for r in actions.results if r.get('outcome') is None]
        ends = [r for r in actions.results if r.get('outcome') is not None]
        for result in starts:
            self.result_pub.publish(String(data=json.dumps(result)))
        for record in actions.records:
            self.events_pub.publish(String(data=json.dumps(record.as_dict())))
        for result in ends:
            self.result_pub.publish(String(data=json.dumps(result)))
        if actions.state is not None:
            self.state_pub.publish(String(data=actions.state))
        if actions.gripper is not None:
            self._call(self.gripper_client, actions.gripper)
        if actions.command is not None:
            self._send(*actions.command)
        if actions.enable is not None:
            self._call(self.enable_client, actions.enable)
        for level, text in actions.log:
            if level == 'info':
                self.get_logger().info(text)
            else:
                self.get_logger().warning(text)
        if actions.results and actions.results[-1].get('outcome') is not None:
            self.get_logger().info(json.dumps(actions.results[-1]))

    def _send(self, at_ns: int, command) -> None:
        pose_msg = PoseStamped()
        set_header(pose_msg, at_ns)
        x, y, z, yaw = (float(v) for v in command.pose)
        pose_msg.pose.position.x, pose_msg.pose.position.y, pose_msg.pose.position.z = x, y, z
        set_yaw(pose_msg.pose.orientation, yaw)
        velocity_msg = TwistStamped()
        set_header(velocity_msg, at_ns)
        vx, vy, vz, wz = (float(v) for v in command.velocity)
        velocity_msg.twist.linear.x, velocity_msg.twist.linear.y = vx, vy
        velocity_msg.twist.linear.z, velocity_msg.twist.angular.z = vz, wz
        force_msg = WrenchStamped()
        set_header(force_msg, at_ns)
        fx, fy, fz, mz = (float(v) for v in command.force)
        force_msg.wrench.force.x, force_msg.wrench.force.y = fx, fy
        force_msg.wrench.force.z, force_msg.wrench.torque.z = fz, mz
        self.attractor_pub.publish(pose_msg)
        self.velocity_pub.publish(velocity_msg)
        self.force_pub.publish(force_msg)

    def destroy_node(self) -> None:
        """End a running assembly first at a stop: its final result names the cause."""
        if self.core.running:
            reason = stop_reason()
            self._act(self.core.fail(reason))
            self.get_logger().warning(f'assembly ended at stop: {reason}')
        # The results are reliable: a sample a loaded subscriber (the recorder) missed is
        # repaired only on the writer's next heartbeat, so the node waits for every
        # subscriber's acknowledgement before its publisher goes (bringup stops the
        # supervisor first, the recorder last).
        allow_stop_time(STOP_AFTER_ACK_WAIT_S)
        if not self.result_pub.wait_for_all_acked(Duration(seconds=FINAL_RESULT_ACK_S)):
            self.get_logger().warning(f'/assembly/result: not acknowledged by every '
                                      f'subscriber within {FINAL_RESULT_ACK_S} s')
        super().destroy_node()

    def _on_breakaway(self, msg: String) -> None:
        try:
            state = json.loads(msg.data)
            cause = str(state.get('cause') or 'cause not given') if state['tripped'] else ''
        except (ValueError, KeyError, TypeError, AttributeError):
            self.get_logger().error(f'/adept_sim/breakaway: not a break-away state: '
                                    f'{msg.data[:80]!r}')
            return
        self._act(self.core.breakaway_changed(cause))

    def _on_gripper_state(self, msg) -> None:
        self._act(self.core.gripper_changed(bool(msg.data)))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        if any(status.name == f'/{CONTROLLER_NODE}' for status in msg.status):
            self.controller_heartbeat = time.monotonic()

    def _controller_alive(self) -> bool:
        """In the ROS graph, and (once heard) reporting on /diagnostics."""
        beat = self.controller_heartbeat
        return CONTROLLER_NODE in self.get_node_names() \
            and (beat is None or time.monotonic() - beat < CONTROLLER_SILENT_S)

    def _controller_unsubscribed(self) -> tuple:
        """Our command topics (as resolved, remappings applied) nac_controller does not read."""
        return tuple(publisher.topic_name
                     for publisher in (self.attractor_pub, self.velocity_pub, self.force_pub)
                     if not any(info.node_name == CONTROLLER_NODE for info in
                                self.get_subscriptions_info_by_topic(publisher.topic_name)))

    def _check_controller(self) -> None:
        self.core.controller_alive = self._controller_alive()
        self.core.controller_unsubscribed = self._controller_unsubscribed() \
            if self.core.controller_alive else ()

    def _watchdog(self) -> None:
        self._check_controller()
        self.core.clock_publishers = self.count_publishers('/clock')
        self._act(self.core.watchdog(time.monotonic()))

    def _publish_diagnostics(self) -> None:
        core = self.core
        values = {'state': core.state_name, 'running': core.running,
                  'assemblies': core.runs, 'last_outcome': core.last_outcome,
                  'controller_mode': core.controller_mode, 'ticks': core.ticks,
                  'commands_sent': core.throttle.sent_count,
                  'commands_skipped': core.throttle.skipped,
                  'fixture': core.task.name if core.task else '',
                  'registered': ' '.join(self.assemblies)}
        now = time.monotonic()
        for stream in ('joints', 'wrench'):       # the watchdog's view of the sensed data
            arrived = core.last_arrival.get(stream)
            values[f'{stream}_age_s'] = f'{now - arrived:.2f}' if arrived is not None else 'never'
        values['controller_alive'] = core.controller_alive
        values['controller_unsubscribed'] = ' '.join(core.controller_unsubscribed) or '-'
        values['breakaway'] = core.breakaway or 'engaged'
        level, message = DiagnosticStatus.OK, 'running' if core.running else 'idle'
        if core.task is not None:
            values['task_seed'] = core.task.seed
            if not core.running:
                values['start_refused_because'] = core.not_ready(core.task.name, now) or '-'
        if core.breakaway or not core.controller_alive or core.controller_unsubscribed:
            level = DiagnosticStatus.WARN
            message = f'{message}; ' + (
                'break-away tripped' if core.breakaway else 'no live nac_controller'
                if not core.controller_alive else
                f"nac_controller does not read {' '.join(core.controller_unsubscribed)}")
        publish_diagnostics(self, self.diag_pub, diagnostic_status(
            self, level=level, message=message, values=values))


def stop_reason() -> str:
    """Why the graph stops: bringup's reason file (a node that died), else a stop request."""
    path = os.environ.get(STOP_REASON_ENV)
    if path:
        try:
            with open(path, encoding='utf-8') as f:
                text = f.read().strip()
            if text:
                return text
        except OSError:
            pass
    return 'the graph was stopped (SIGINT or SIGTERM) during the assembly'


def main(args=None) -> None:
    """Entry point of the assembly_supervisor executable."""
    run_node(SupervisorNode, args, name='assembly_supervisor', give_up_after_s=STOP_GIVE_UP_S)


if __name__ == '__main__':
    main()
