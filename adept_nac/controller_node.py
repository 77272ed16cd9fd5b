"""nac_controller: the AdeptOne's controller node: modes nac, nac_original, ifc, pd.

A thin adapter over adept_nac.cycle.ControllerCycle. Lockstep: for each step k it waits for
/joint_states and /ft_sensor/wrench stamped k, runs one cycle and publishes /joint_commands
stamped k. Targets: a Cartesian pose on /nac/attractor (x, y, z, yaw of the tip frame) or
joints on /nac/joint_target; a message stamped in the future takes effect at that sim time
(scripted runs stay deterministic). The active mode is published latched on /nac/mode.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
import numpy as np
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool

from adept_common.frames import BASE_FRAME, TOOL_FRAME, UNTARED_FRAME
from adept_common.resources import resolve
from adept_common.robot import JOINT_NAMES, RobotModel
from adept_common.ros.fast_cdr import joint_state_layout, wrench_stamped_layout
from adept_common.ros.intra_process import lockstep_publisher, lockstep_subscription
from adept_common.ros.messages import (arm_values, decode_wrench, parse_joint_state, stamp_to_ns,
                                       yaw_of)
from adept_common.ros.node import (accept, describe, diagnostic_status, publish_diagnostics,
                                   refuse, run_node, STOP_GIVE_UP_S, wall_timer)
from adept_common.ros.qos import LATCHED_QOS
from adept_common.small_vectors import all_finite, finite_array
from adept_common.stamp_sync import StampSync
from adept_nac.admittance import (AdmittanceGains, AXES, DEFAULT_ADMITTANCE, default_gains,
                                  ForceOverride)
from adept_nac.control import (ControlConfigError, DEFAULT_PD, IdentifiedParams, PdGains,
                               RawSettings)
from adept_nac.cycle import ControllerCycle, MODES

GAIN_PARAMETERS = tuple(DEFAULT_PD)
ADMITTANCE_PARAMETERS = tuple(DEFAULT_ADMITTANCE)
# Mode raw (robot identification): parameter name -> RawSettings field.
RAW_PARAMETERS = {'raw_servo': 'servo', 'raw_effort': 'effort', 'raw_coulomb_ff': 'coulomb_ff',
                  'raw_sine_amplitude': 'sine_amplitude',
                  'raw_sine_frequency_hz': 'sine_frequency_hz'}


# The stability checks a gain parameter's value must pass (ros2 param describe).
_SERVO = ('with {other}, the joint servo on the robot must converge at the control period '
          '(spectral radius <= 1 over the elbow range), else the set is refused')
_MODEL = ('with {other}, the NAC model must converge at the control period (spectral '
          'radius <= 1 over the reach), else the set is refused')
STABILITY = {'kp': _SERVO.format(other='kd'), 'kd': _SERVO.format(other='kp'),
             'nac_kp': _SERVO.format(other='nac_kv'), 'nac_kv': _SERVO.format(other='nac_kp'),
             'k_vir': _MODEL.format(other='b_vir'), 'b_vir': _MODEL.format(other='k_vir')}


class ControllerNode(Node):
    """Parameters and messages in, one ControllerCycle per step, commands out."""

    def __init__(self, *, intra_process=None, **kwargs) -> None:
        super().__init__('nac_controller', **kwargs)
        p = self.declare_parameter
        p('mode', 'nac', describe(f"control law, one of {', '.join(MODES)}"))
        for name, value in DEFAULT_PD.items():
            p(name, value, describe(f'pd: {name} per joint (joint1..joint4, SI units)',
                                    constraints=STABILITY.get(name, '')))
        for name, value in DEFAULT_ADMITTANCE.items():
            p(name, value, describe(f'nac/ifc: {name} (x, y, z, yaw; 4 values or 16 for '
                                    '4x4 matrices; SI units)',
                                    constraints=STABILITY.get(name, '')))
        raw = RawSettings()
        for name, field in RAW_PARAMETERS.items():
            value = getattr(raw, field)
            p(name, list(value) if isinstance(value, tuple) else value,
              describe(f'raw: {field} (per actuator motor1..motor4 where 4 values; SI units)'))
        p('dt_s', 0.001, describe('control period (s)', read_only=True, low=1e-4, high=0.01))
        p('identified_file', 'config/identified.yaml',
          describe("the controller's robot parameters", read_only=True))
        p('urdf_file', 'urdf/adept_one.urdf', describe('robot description', read_only=True))
        p('tip_frame', TOOL_FRAME, describe('frame the attractor pose refers to',
                                            read_only=True))
        p('initial_target', Parameter.Type.DOUBLE_ARRAY,
          describe('tip pose (x, y, z, yaw) to go to at start; unset: hold', read_only=True))
        mode = self.get_parameter('mode').value
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got '{mode}'")
        model = RobotModel.from_file(resolve(self.get_parameter('urdf_file').value),
                                     tip_frame=self.get_parameter('tip_frame').value)
        self.cycle = ControllerCycle(
            model, IdentifiedParams.load(resolve(self.get_parameter('identified_file').value)),
            pd_gains=self._gains_from({}), admittance_gains=self._admittance_from({}),
            dt_s=self.get_parameter('dt_s').value, mode=mode)
        self.cycle.request_raw(self._raw_from({}))
        try:
            initial = list(self.get_parameter('initial_target').value)
        except ParameterUninitializedException:
            initial = []        # unset: hold where the robot is
        if initial:
            reason = self.cycle.push_attractor(0, initial)
            if reason and mode == 'pd':
                raise ValueError(f'initial_target: {reason}')
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.cmd_pub = lockstep_publisher(self, JointState, '/joint_commands', intra_process)
        self.state_pub = lockstep_publisher(self, JointState, '/nac/state')
        self.virtual_pub = lockstep_publisher(self, WrenchStamped, '/nac/virtual_wrench')
        self.mode_pub = self.create_publisher(String, '/nac/mode', LATCHED_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.sync = StampSync(('joints', 'wrench'), self._on_step, repeat=self._republish)
        self._last_command = None
        self.rejected = 0
        self.sensor_tared = False
        self.last_wrench = np.zeros(4)
        self.last_joints = None
        # Lockstep traffic as CDR bytes in fixed layouts (adept_common.ros.fast_cdr).
        self.joint_layout = joint_state_layout(JOINT_NAMES, position=4, velocity=4, effort=4)
        self.wrench_layouts = {BASE_FRAME: wrench_stamped_layout(BASE_FRAME)}
        self.command_layout = joint_state_layout(JOINT_NAMES, position=0, velocity=0, effort=4)
        self.state_layout = joint_state_layout(JOINT_NAMES, position=4, velocity=0, effort=0)
        self.virtual_layout = wrench_stamped_layout(BASE_FRAME)
        lockstep_subscription(self, JointState, '/joint_states', self._on_joints, intra_process)
        lockstep_subscription(self, WrenchStamped, '/ft_sensor/wrench', self._on_wrench,
                              intra_process)
        self.create_subscription(PoseStamped, '/nac/attractor', self._on_attractor, 10)
        self.create_subscription(TwistStamped, '/nac/attractor_velocity',
                                 self._on_attractor_velocity, 10)
        self.create_subscription(WrenchStamped, '/nac/force_command', self._on_force_command,
                                 10)
        self.create_subscription(JointState, '/nac/joint_target', self._on_joint_target, 10)
        self.create_service(SetBool, '/nac/enable', self._on_enable)
        wall_timer(self, 1.0, self._publish_diagnostics)
        self._publish_mode()

    # --- parameters --------------------------------------------------------------------
    def _gains_from(self, overrides: dict) -> PdGains:
        values = {name: overrides.get(name, self.get_parameter(name).value)
                  for name in GAIN_PARAMETERS}
        return PdGains.create(kp=values['kp'], kd=values['kd'], ki=values['ki'],
                              integral_limit=values['integral_limit'],
                              max_velocity=values['max_joint_velocity'])

    def _admittance_from(self, overrides: dict) -> AdmittanceGains:
        values = {name: overrides.get(name, self.get_parameter(name).value)
                  for name in ADMITTANCE_PARAMETERS}
        return default_gains(**values)

    def _raw_from(self, overrides: dict) -> RawSettings:
        values = {field: overrides.get(name, self.get_parameter(name).value)
                  for name, field in RAW_PARAMETERS.items()}
        return RawSettings.create(**values)

    def _on_set_parameters(self, params):
        overrides = {p.name: p.value for p in params}
        if 'mode' in overrides and overrides['mode'] not in MODES:
            return refuse(f"unknown mode '{overrides['mode']}'; available: {', '.join(MODES)}")
        try:
            gains = self._gains_from(overrides) \
                if any(name in overrides for name in GAIN_PARAMETERS) else None
            admittance = self._admittance_from(overrides) \
                if any(name in overrides for name in ADMITTANCE_PARAMETERS) else None
            raw = self._raw_from(overrides) \
                if any(name in overrides for name in RAW_PARAMETERS) else None
            # Checked before anything is applied.
            if gains is not None:
                self.cycle.check_pd_gains(gains)
            if admittance is not None:
                self.cycle.admittance.check_gains(admittance)
        except ControlConfigError as error:
            return refuse(str(error))
        # Applied between cycles, never mid-cycle.
        if gains is not None:
            self.cycle.request_gains(gains)
        if admittance is not None:
            self.cycle.request_admittance(admittance)
        if raw is not None:
            self.cycle.request_raw(raw)
        if 'mode' in overrides:
            self.cycle.request_mode(overrides['mode'])
        return accept()

    # --- targets -----------------------------------------------------------------------
    def _reject(self, reason: str) -> None:
        self.rejected += 1
        self.get_logger().warning(f'rejected input: {reason} ({self.rejected} so far)',
                                  throttle_duration_sec=1.0)

    def _on_attractor(self, msg: PoseStamped) -> None:
        position, orientation = msg.pose.position, msg.pose.orientation
        values = [position.x, position.y, position.z, orientation.x, orientation.y,
                  orientation.z, orientation.w]
        if not all_finite(values):
            self._reject('non-finite attractor')
            return
        pose = np.array([position.x, position.y, position.z, yaw_of(orientation)])
        reason = self.cycle.push_attractor(stamp_to_ns(msg.header.stamp), pose)
        if reason:
            self._reject(reason)

    def _on_attractor_velocity(self, msg: TwistStamped) -> None:
        twist = msg.twist
        values = [twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.z]
        if not all_finite(values):
            self._reject('non-finite attractor velocity')
            return
        self.cycle.push_velocity(stamp_to_ns(msg.header.stamp), values)

    def _on_force_command(self, msg: WrenchStamped) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        values = np.array([f.x, f.y, f.z, t.z])
        if np.any(np.isinf(values)):
            self._reject('infinite force command (NaN releases an axis)')
            return
        selection = np.isfinite(values)
        self.cycle.push_force(stamp_to_ns(msg.header.stamp),
                              ForceOverride(selection, np.where(selection, values, 0.0)))

    def _on_joint_target(self, msg: JointState) -> None:
        target = arm_values(msg.name, msg.position)
        if target is None:
            self._reject('joint target needs finite positions of joint1..joint4')
            return
        reason = self.cycle.push_joint_target(stamp_to_ns(msg.header.stamp), target)
        if reason:
            self._reject(reason)

    def _on_enable(self, request, response):
        """Disable: zero effort from the next cycle (thesis ACCEPT); enable: hold, bumpless."""
        self.cycle.request_enable(request.data)
        response.success = True
        response.message = 'enabled' if request.data else 'disabled: zero effort'
        return response

    # --- control cycle -----------------------------------------------------------------
    def _on_joints(self, data: bytes) -> None:
        parsed = parse_joint_state(self.joint_layout, data, ('position', 'velocity'))
        if parsed is None:
            fast = self.joint_layout.decode(data)
            if fast is None or self.last_joints is None:
                self._reject('malformed joint state')
                return
            # Non-finite values in the lockstep layout: rejected, the last valid ones held.
            self._reject('non-finite joint state (the last valid one is held)')
            parsed = (fast[0], self.last_joints)
        stamp_ns, joints = parsed
        self.last_joints = {k: v.copy() for k, v in joints.items()}
        if self.cycle.is_stale(stamp_ns):
            # No wrench for too long (realtime): answer from the joints alone, in safe hold.
            self._on_step(stamp_ns, {'joints': joints, 'wrench': np.zeros(4)}, stale=True)
            return
        self.sync.put('joints', stamp_ns, joints)

    def _on_wrench(self, data: bytes) -> None:
        decoded = decode_wrench(self.wrench_layouts, data)
        if decoded is None:
            self._reject('malformed wrench')
            return
        stamp_ns, wrench, frame = decoded
        self.sensor_tared = frame != UNTARED_FRAME
        if finite_array(wrench):
            self.last_wrench = wrench[[0, 1, 2, 5]].copy()
        else:
            self._reject('non-finite wrench (the last valid one is held)')
        self.cycle.wrench_arrived(stamp_ns)
        self.sync.put('wrench', stamp_ns, self.last_wrench)

    def _on_step(self, stamp_ns: int, inputs: dict, stale: bool = False) -> None:
        joints = inputs['joints']
        mode = self.cycle.mode
        out = self.cycle.step(stamp_ns, joints['position'], joints['velocity'],
                              inputs['wrench'], tared=self.sensor_tared, stale=stale)
        for event in out.events:
            self.get_logger().info(event)
        self._last_command = self.command_layout.encode(stamp_ns, effort=out.command)
        self.cmd_pub.publish(self._last_command)
        # The diagnostic streams go to matched subscribers only (a recorder, an echo, a
        # plot): nobody listening, the encoding and the publish are not worth 1 kHz.
        if self.state_pub.get_subscription_count():
            self.state_pub.publish(self.state_layout.encode(stamp_ns, position=out.state))
        if out.f_vir is not None and self.virtual_pub.get_subscription_count():
            f = out.f_vir
            self.virtual_pub.publish(self.virtual_layout.encode(
                stamp_ns, wrench=[f[0], f[1], f[2], 0.0, 0.0, f[3]]))
        if self.cycle.mode != mode:
            self._publish_mode()

    def _publish_mode(self) -> None:
        self.mode_pub.publish(String(data=self.cycle.mode))

    def _republish(self) -> None:
        if self._last_command is not None:
            self.cmd_pub.publish(self._last_command)

    def _publish_diagnostics(self) -> None:
        c = self.cycle
        level = DiagnosticStatus.WARN if self.rejected or c.safe_hold else DiagnosticStatus.OK
        publish_diagnostics(self, self.diag_pub, diagnostic_status(
            self, level=level, message=f'mode {c.mode}', values={
                'mode': c.mode, 'cycles': c.cycles, 'rejected_inputs': self.rejected,
                'saturated_cycles': c.saturated_cycles,
                'distance_clamps': c.distance_clamps, 'wrench_clamps': c.wrench_clamps,
                'model_limit_stops': c.model_limit_stops,
                'attractor_clamps': c.attractor_clamps, 'force_clamps': c.force_clamps,
                'velocity_clamps': c.velocity_clamps, 'sensed_clamps': c.sensed_clamps,
                'nonfinite_commands': c.nonfinite_commands,
                'safe_hold': c.safe_hold, 'stale_sensor_cycles': c.stale_cycles,
                'force_override': ' '.join(AXES[i] for i in
                                           np.flatnonzero(c.track.override.selection)),
                'enabled': c.enabled, 'late_commands': c.track.late,
                'target_reached': c.pd.settled}))


def main(args=None) -> None:
    """Entry point of the nac_controller executable."""
    run_node(ControllerNode, args, name='nac_controller', give_up_after_s=STOP_GIVE_UP_S)


if __name__ == '__main__':
    main()
