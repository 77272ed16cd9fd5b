"""assembly_supervisor: the hybrid automata as a ROS 2 node (thesis ch. 5).

Ticks the active assembly's automaton once per control cycle on the sensed state of that
step (/joint_states and /ft_sensor/wrench with the same stamp), and sends the controller the
attractor, its velocity and the force override stamped command_lead_s ahead, only when they
change (nac_controller moves the attractor at the commanded velocity in between).
Services /assembly/start_peg_in_hole and /assembly/abort (std_srvs/Trigger). Publishes
/assembly/state (latched), /assembly/events (one JSON object per transition) and
/assembly/result (latched JSON, the same shape for every assembly).
"""

from dataclasses import asdict, fields
import json
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from adept_nac.fast_cdr import joint_state_layout, wrench_stamped_layout
from adept_nac.node_common import (accept, describe, diagnostic_status, LOCKSTEP_QOS,
                                   parse_joint_state, publish_diagnostics,
                                   refuse, run_node, StampSync)
from adept_nac.resources import resolve
from adept_nac.robot_model import JOINT_NAMES, RobotModel
from adept_sim.tasks import PegInHoleTask, TaskError
from assembly_supervisor.automaton import AutomatonError, Sense
from assembly_supervisor.peg_in_hole import peg_run, PegParams

LATCHED_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
NS = 1_000_000_000
PEG_PREFIX = 'peg_in_hole.'
ASSEMBLY_MODES = ('nac', 'nac_original', 'ifc')
# A run whose sensed data stop for this long (wall time) has lost its graph.
STALL_S = 5.0
# Re-send the attractor when the controller's extrapolation drifts past these (m, rad; on
# the spring axes only) or the velocity changes by more (m/s, rad/s): a straight segment
# is one message, a spiral some tens per second.
POSE_TOLERANCE = 5e-5
VELOCITY_TOLERANCE = 2e-3


def _msg_stamp(msg, stamp_ns: int) -> None:
    msg.header.frame_id = 'base_link'
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), NS)


class SupervisorNode(Node):
    """Runs one assembly at a time on request."""

    def __init__(self, **kwargs) -> None:
        super().__init__('assembly_supervisor', **kwargs)
        p = self.declare_parameter
        p('command_lead_s', 0.005, describe('commands take effect this far ahead of the step '
                                            'they answer (sim time)', low=0.0, high=0.1))
        p('urdf_file', 'urdf/adept_one.urdf', describe('robot description', read_only=True))
        p('diagnostics_period_s', 1.0, describe('wall period of /diagnostics',
                                                read_only=True, low=0.05, high=60.0))
        defaults = PegParams()
        for f in fields(PegParams):
            value = getattr(defaults, f.name)
            p(PEG_PREFIX + f.name, value,
              describe(f'peg-in-hole automaton: {f.name} (SI units); applies to the next '
                       'assembly'))
        self.model = RobotModel.from_file(resolve(self.get_parameter('urdf_file').value))
        self.lead_ns = int(round(self.get_parameter('command_lead_s').value * NS))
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
        self.joint_layout = joint_state_layout(JOINT_NAMES, position=4, velocity=4, effort=4)
        self.wrench_layout = wrench_stamped_layout('base_link')
        self.sync = StampSync(('joints', 'wrench'), self._on_step)
        self.create_subscription(JointState, '/joint_states', self._on_joints, LOCKSTEP_QOS,
                                 raw=True)
        self.create_subscription(WrenchStamped, '/ft_sensor/wrench', self._on_wrench,
                                 LOCKSTEP_QOS, raw=True)
        self.create_subscription(String, '/scene/task', self._on_task, LATCHED_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)
        self.create_service(Trigger, '/assembly/start_peg_in_hole', self._on_start_peg)
        self.create_service(Trigger, '/assembly/abort', self._on_abort)
        self.create_timer(self.get_parameter('diagnostics_period_s').value,
                          self._publish_diagnostics)
        self.create_timer(0.5, self._watchdog)

        self.task = None                 # the fixture adept_sim reports
        self.controller_mode = None      # from nac_controller's diagnostics
        self.sensor_tared = False
        self.last_sense = None
        self.last_sense_wall = None
        self.run = None
        self.reported = False
        self.pending_start = None
        self.sent = None                 # (stamp_ns, Command) last sent to the controller
        self.gripper = None
        self.runs = 0
        self.last_outcome = ''
        self.ticks = 0
        self.sent_commands = 0
        self.skipped = 0
        self._set_state('IDLE')

    # --- parameters --------------------------------------------------------------------
    def _peg_params(self, overrides: dict) -> PegParams:
        values = {}
        for f in fields(PegParams):
            name = PEG_PREFIX + f.name
            values[f.name] = overrides.get(name, self.get_parameter(name).value)
        return PegParams.create(**values)

    def _on_set_parameters(self, params):
        overrides = {p.name: p.value for p in params}
        if any(name.startswith(PEG_PREFIX) for name in overrides):
            try:
                self._peg_params(overrides)
            except (AutomatonError, TypeError) as error:
                return refuse(str(error))
        if 'command_lead_s' in overrides:
            self.lead_ns = int(round(overrides['command_lead_s'] * NS))
        return accept()

    # --- inputs ------------------------------------------------------------------------
    def _on_task(self, msg: String) -> None:
        try:
            data = json.loads(msg.data)
        except json.JSONDecodeError:
            self.get_logger().error('unreadable /scene/task')
            return
        if data.get('name') != 'peg_in_hole':
            self.task = None
            return
        try:
            self.task = PegInHoleTask.from_json(msg.data)
        except TaskError as error:
            self.get_logger().error(f'/scene/task: {error}')
            self.task = None

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith('nac_controller'):
                values = {kv.key: kv.value for kv in status.values}
                self.controller_mode = values.get('mode', self.controller_mode)

    def _on_joints(self, data: bytes) -> None:
        parsed = parse_joint_state(self.joint_layout, data, ('position',))
        if parsed is not None:
            self.sync.put('joints', parsed[0], parsed[1]['position'])

    def _on_wrench(self, data: bytes) -> None:
        # The lockstep layout (frame base_link) decodes directly; any other (frame 'untared'
        # before ft_sensor's tare, a foreign publisher) is deserialized.
        fast = self.wrench_layout.decode(data)
        if fast is not None:
            stamp_ns, wrench, tared = fast[0], fast[1]['wrench'], True
        else:
            msg = deserialize_message(data, WrenchStamped)
            f, t = msg.wrench.force, msg.wrench.torque
            stamp_ns = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
            wrench = np.array([f.x, f.y, f.z, t.x, t.y, t.z])
            tared = msg.header.frame_id != 'untared'
        self.sensor_tared = tared
        if np.isfinite(wrench).all():
            self.sync.put('wrench', stamp_ns, wrench[[0, 1, 2, 5]])

    # --- services ----------------------------------------------------------------------
    def _not_ready(self) -> str:
        if self.run is not None and not self.run.finished or self.pending_start is not None:
            return f'an assembly is running ({self.run.meta["task"] if self.run else "starting"})'
        if self.task is None:
            return 'adept_sim reports no peg_in_hole fixture (set its task parameter to ' \
                   'peg_in_hole and call /adept_sim/reset)'
        if self.last_sense_wall is None or time.monotonic() - self.last_sense_wall > 1.0:
            return 'no joint states and wrench of the same step lately (is the graph up?)'
        if not self.sensor_tared:
            return 'the force sensor is not tared yet'
        if self.controller_mode is None:
            return 'no diagnostics from nac_controller yet'
        if self.controller_mode not in ASSEMBLY_MODES:
            return (f"nac_controller is in mode '{self.controller_mode}'; an assembly needs "
                    f"{', '.join(ASSEMBLY_MODES)}")
        return ''

    def _on_start_peg(self, request, response):
        reason = self._not_ready()
        if not reason:
            try:
                params = self._peg_params({})
            except AutomatonError as error:
                reason = str(error)
        response.success = not reason
        if reason:
            response.message = f'refused: {reason}'
            self.get_logger().warning(response.message)
            return response
        self.pending_start = peg_run(self.task, params, controller=self.controller_mode)
        self._call(self.enable_client, True)
        response.message = (f'peg_in_hole started: seed {self.task.seed}, {self.task.layers} '
                            f'layers, strategy {params.strategy}')
        self.get_logger().info(response.message)
        return response

    def _on_abort(self, request, response):
        if self.run is None or self.run.finished:
            response.success = False
            response.message = 'no assembly is running'
            return response
        self.run.abort('aborted on request (/assembly/abort)')
        self._finish()
        response.success = True
        response.message = 'aborted'
        return response

    def _call(self, client, value: bool) -> None:
        if client.service_is_ready():
            client.call_async(SetBool.Request(data=bool(value)))
        else:
            self.get_logger().error(f'{client.srv_name} is not available')

    # --- the control cycle -------------------------------------------------------------
    def _on_step(self, stamp_ns: int, inputs: dict) -> None:
        pose = self.model.forward_kinematics(inputs['joints'])
        sense = Sense(t=stamp_ns / NS, pose=pose, wrench=np.array(inputs['wrench'], float))
        if self.last_sense is not None and sense.t < self.last_sense.t:
            self._world_restarted('sim time went backwards (adept_sim reset) during the '
                                  'assembly')
        self.last_sense = sense
        self.last_sense_wall = time.monotonic()
        if self.pending_start is not None:
            self.run, self.pending_start = self.pending_start, None
            self.reported = False
            self.sent = None
            self.gripper = None
            self.runs += 1
            self.run.start(sense)
            # The start result first: a per-assembly recorder opens its file on it.
            self.result_pub.publish(String(data=json.dumps(self.run.result())))
            self._publish_records(self.run.automaton.history)
        if self.run is None:
            return
        command, records = self.run.tick(sense)
        self.ticks += 1
        self._publish_records(records)
        self._send(stamp_ns, command)
        if self.run.finished:
            self._finish()

    def _publish_records(self, records) -> None:
        for record in records:
            self.events_pub.publish(String(data=json.dumps(record.as_dict())))
        if records:
            self._set_state(self.run.state)

    def _send(self, stamp_ns: int, command) -> None:
        if command.gripper is not None and command.gripper != self.gripper:
            self.gripper = command.gripper
            self._call(self.gripper_client, command.gripper)
        if self.sent is not None:
            sent_ns, sent = self.sent
            spring = np.isnan(command.force)
            drift = np.abs(sent.at((stamp_ns + self.lead_ns - sent_ns) / NS) - command.pose)
            same_force = np.array_equal(np.isnan(sent.force), spring) and \
                np.allclose(np.nan_to_num(sent.force), np.nan_to_num(command.force))
            if same_force and sent.enabled == command.enabled \
                    and np.all(np.abs(sent.velocity - command.velocity) < VELOCITY_TOLERANCE) \
                    and np.all(drift[spring] < POSE_TOLERANCE):
                self.skipped += 1
                return
        at_ns = stamp_ns + self.lead_ns
        pose_msg = PoseStamped()
        _msg_stamp(pose_msg, at_ns)
        x, y, z, yaw = (float(v) for v in command.pose)
        pose_msg.pose.position.x, pose_msg.pose.position.y, pose_msg.pose.position.z = x, y, z
        pose_msg.pose.orientation.z, pose_msg.pose.orientation.w = (math.sin(yaw / 2),
                                                                    math.cos(yaw / 2))
        velocity_msg = TwistStamped()
        _msg_stamp(velocity_msg, at_ns)
        vx, vy, vz, wz = (float(v) for v in command.velocity)
        velocity_msg.twist.linear.x, velocity_msg.twist.linear.y = vx, vy
        velocity_msg.twist.linear.z, velocity_msg.twist.angular.z = vz, wz
        force_msg = WrenchStamped()
        _msg_stamp(force_msg, at_ns)
        fx, fy, fz, mz = (float(v) for v in command.force)
        force_msg.wrench.force.x, force_msg.wrench.force.y = fx, fy
        force_msg.wrench.force.z, force_msg.wrench.torque.z = fz, mz
        self.attractor_pub.publish(pose_msg)
        self.velocity_pub.publish(velocity_msg)
        self.force_pub.publish(force_msg)
        if self.sent is None or self.sent[1].enabled != command.enabled:
            self._call(self.enable_client, command.enabled)
        self.sent = (stamp_ns + self.lead_ns, command)
        self.sent_commands += 1

    def _finish(self) -> None:
        """Publish and log the result of a finished run, once."""
        if self.reported:
            return
        self.reported = True
        result = self.run.result()
        self.last_outcome = result['outcome']
        text = json.dumps(result)
        self.result_pub.publish(String(data=text))
        self._set_state(self.run.state)
        line = (f'assembly {result["task"]} {result["outcome"]} in '
                f'{result["total_time_s"]} s (sim): {text}')
        # rclpy refuses one call site logging at two severities: two call sites.
        if result['success']:
            self.get_logger().info(line)
        else:
            self.get_logger().warning(line)

    def _watchdog(self) -> None:
        if self.run is None or self.run.finished or self.last_sense_wall is None:
            return
        if time.monotonic() - self.last_sense_wall > STALL_S:
            self._fail(f'no sensed data for {STALL_S:g} s (the graph stopped)')

    def _world_restarted(self, reason: str) -> None:
        """Handle a simulator reset: end the run (failed if still going), re-enable, idle."""
        if self.run is None:
            return
        self._fail(reason)
        self.run = None
        self.sent = None
        self._call(self.enable_client, True)
        self._set_state('IDLE')

    def _fail(self, reason: str) -> None:
        if self.run is not None and not self.run.finished:
            self.run.fail(reason)
        if self.run is not None:
            self._finish()

    def _set_state(self, name: str) -> None:
        self.state_pub.publish(String(data=name))

    def _publish_diagnostics(self) -> None:
        running = self.run is not None and not self.run.finished
        values = {'state': self.run.state if self.run else 'IDLE', 'running': running,
                  'assemblies': self.runs, 'last_outcome': self.last_outcome,
                  'controller_mode': self.controller_mode, 'ticks': self.ticks,
                  'commands_sent': self.sent_commands, 'commands_skipped': self.skipped,
                  'fixture': self.task.name if self.task else ''}
        if self.task is not None:
            values['task_seed'] = self.task.seed
        values.update({PEG_PREFIX + k: v for k, v in asdict(self._peg_params({})).items()
                       if k == 'strategy'})
        publish_diagnostics(self, self.diag_pub, diagnostic_status(
            self, level=DiagnosticStatus.OK, message='running' if running else 'idle',
            values=values))


def main(args=None) -> None:
    """Entry point of the assembly_supervisor executable."""
    run_node(SupervisorNode, args)


if __name__ == '__main__':
    main()
