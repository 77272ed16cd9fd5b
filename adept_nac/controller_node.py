"""nac_controller: the AdeptOne's controller node: modes nac, nac_original, ifc, pd.

Lockstep: for each step k it waits for /joint_states and /ft_sensor/wrench stamped k, computes
the actuator efforts and publishes /joint_commands stamped k. Targets: a Cartesian pose on
/nac/attractor (x, y, z, yaw of the tip frame) or joints on /nac/joint_target; a message
stamped in the future takes effect at that sim time (scripted runs stay deterministic).
"""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
import numpy as np
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from adept_nac.admittance import (AdmittanceController, AdmittanceGains, DEFAULT_ADMITTANCE,
                                  ForceOverride, MODES as ADMITTANCE_MODES)
from adept_nac.attractor import AttractorTrack
from adept_nac.control import (actuator_command, ControlConfigError, IdentifiedParams,
                               JointPd, PdGains)
from adept_nac.fast_cdr import joint_state_layout, wrench_stamped_layout
from adept_nac.node_common import (accept, all_finite, arm_values, describe, diagnostic_status,
                                   LOCKSTEP_QOS, parse_joint_state,
                                   publish_diagnostics, refuse, run_node, stamp_to_ns,
                                   StampSync)
from adept_nac.resources import resolve
from adept_nac.robot_model import JOINT_NAMES, RobotModel, RobotModelError

MODES = ('pd',) + ADMITTANCE_MODES
UNTARED_FRAME = 'untared'                  # ft_sensor's frame id before its start-up tare
STALE_WRENCH_NS = 20_000_000               # no wrench for 20 ms of sim time: safe hold
GAIN_PARAMETERS = ('kp', 'kd', 'ki', 'integral_limit', 'max_joint_velocity')
ADMITTANCE_PARAMETERS = ('k_vir', 'b_vir', 'nac_kp', 'nac_kv', 'max_distance', 'max_wrench')
# Defaults: critically damped on the identified inertias (6.5, 2.1, 18, 0.008); integral
# clamped near the Coulomb levels (8, 4.5, 12, 0.37) so it only removes stiction offsets.
DEFAULT_GAINS = {
    'kp': [6000.0, 3000.0, 40000.0, 60.0],
    'kd': [390.0, 160.0, 1700.0, 1.4],
    'ki': [20000.0, 10000.0, 200000.0, 200.0],
    'integral_limit': [12.0, 7.0, 20.0, 0.6],
    'max_joint_velocity': [1.0, 1.0, 0.2, 3.0],
}


def yaw_of(quaternion) -> float:
    """Rotation about z of an xyzw quaternion (the SCARA's only rotation)."""
    q = quaternion
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class ControllerNode(Node):
    """NAC (eq. 4.5; 4.1), IFC (eq. 5.1) or joint PD, all with the corrections of 3.1.3."""

    def __init__(self, **kwargs) -> None:
        super().__init__('nac_controller', **kwargs)
        p = self.declare_parameter
        p('mode', 'nac', describe(f"control law, one of {', '.join(MODES)}"))
        for name, value in DEFAULT_GAINS.items():
            p(name, value, describe(f'pd: {name} per joint (joint1..joint4, SI units)'))
        for name, value in DEFAULT_ADMITTANCE.items():
            p(name, value, describe(f'nac/ifc: {name} (x, y, z, yaw; 4 values or 16 for '
                                    '4x4 matrices; SI units)'))
        p('dt_s', 0.001, describe('control period (s)', read_only=True, low=1e-4, high=0.01))
        p('identified_file', 'config/identified.yaml',
          describe("the controller's robot parameters", read_only=True))
        p('urdf_file', 'urdf/adept_one.urdf', describe('robot description', read_only=True))
        p('tip_frame', 'tcp', describe('frame the attractor pose refers to', read_only=True))
        p('initial_target', Parameter.Type.DOUBLE_ARRAY,
          describe('tip pose (x, y, z, yaw) to go to at start; unset: hold', read_only=True))
        p('seed', 0, describe('common seed (unused by pd)', read_only=True, low=0,
                              high=2**31 - 1, integer=True))
        self.mode = self.get_parameter('mode').value
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got '{self.mode}'")
        self.dt_s = self.get_parameter('dt_s').value
        self.ident = IdentifiedParams.load(resolve(self.get_parameter('identified_file').value))
        self.model = RobotModel.from_file(resolve(self.get_parameter('urdf_file').value),
                                          tip_frame=self.get_parameter('tip_frame').value)
        self.pd = JointPd(self._gains_from({}), self.dt_s)
        self.admittance = AdmittanceController(self.model, self.ident,
                                               self._admittance_from({}), dt_s=self.dt_s,
                                               mode=self.mode if self.mode != 'pd' else 'nac')
        self.pending_admittance = None
        self.pending_mode = None
        self.attractor = None           # (x, y, z, yaw) of the tip frame, this cycle
        self.track = AttractorTrack()   # stamped attractor, velocity and force commands
        self.now_ns = 0
        self.enabled = True
        self.f_env = np.zeros(4)
        self.distance_clamps = 0
        self.wrench_clamps = 0
        self.sensor_tared = False
        self.safe_hold = False
        self.last_wrench = np.zeros(4)
        self.last_wrench_ns = None
        self.last_joints = None
        self.stale_cycles = 0
        self.pending_gains = None
        self.pending_enable = None
        self.pending_targets = []      # (activation ns, joint target)
        try:
            initial = list(self.get_parameter('initial_target').value)
        except ParameterUninitializedException:
            initial = []        # unset: hold where the robot is
        if initial:
            self.pending_targets.append((0, np.asarray(initial, float), self._ik(initial)))
            self.track.push(0, 'pose', np.asarray(initial, float))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.cmd_pub = self.create_publisher(JointState, '/joint_commands', LOCKSTEP_QOS)
        self.state_pub = self.create_publisher(JointState, '/nac/state', LOCKSTEP_QOS)
        self.virtual_pub = self.create_publisher(WrenchStamped, '/nac/virtual_wrench',
                                                 LOCKSTEP_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.sync = StampSync(('joints', 'wrench'), self._on_step, repeat=self._republish)
        self._last_command = None
        # Lockstep traffic as CDR bytes in fixed layouts (adept_nac.fast_cdr).
        self.joint_layout = joint_state_layout(JOINT_NAMES, position=4, velocity=4, effort=4)
        self.wrench_layout = wrench_stamped_layout('base_link')
        self.command_layout = joint_state_layout(JOINT_NAMES, position=0, velocity=0, effort=4)
        self.state_layout = joint_state_layout(JOINT_NAMES, position=4, velocity=0, effort=0)
        self.virtual_layout = wrench_stamped_layout('base_link')
        self.create_subscription(JointState, '/joint_states', self._on_joints, LOCKSTEP_QOS,
                                 raw=True)
        self.create_subscription(WrenchStamped, '/ft_sensor/wrench', self._on_wrench,
                                 LOCKSTEP_QOS, raw=True)
        self.create_subscription(PoseStamped, '/nac/attractor', self._on_attractor, 10)
        self.create_subscription(TwistStamped, '/nac/attractor_velocity',
                                 self._on_attractor_velocity, 10)
        self.create_subscription(WrenchStamped, '/nac/force_command', self._on_force_command,
                                 10)
        self.create_subscription(JointState, '/nac/joint_target', self._on_joint_target, 10)
        self.create_service(SetBool, '/nac/enable', self._on_enable)
        self.create_timer(1.0, self._publish_diagnostics)
        self.cycles = 0
        self.rejected = 0
        self.saturated_cycles = 0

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
        return AdmittanceGains.create(k_vir=values['k_vir'], b_vir=values['b_vir'],
                                      kp=values['nac_kp'], kv=values['nac_kv'],
                                      max_distance=values['max_distance'],
                                      max_wrench=values['max_wrench'])

    def _on_set_parameters(self, params):
        overrides = {p.name: p.value for p in params}
        if 'mode' in overrides and overrides['mode'] not in MODES:
            return refuse(f"unknown mode '{overrides['mode']}'; available: {', '.join(MODES)}")
        try:
            gains = self._gains_from(overrides) \
                if any(name in overrides for name in GAIN_PARAMETERS) else None
            admittance = self._admittance_from(overrides) \
                if any(name in overrides for name in ADMITTANCE_PARAMETERS) else None
        except ControlConfigError as error:
            return refuse(str(error))
        # Applied between cycles, never mid-cycle.
        if gains is not None:
            self.pending_gains = gains
        if admittance is not None:
            self.pending_admittance = admittance
        if 'mode' in overrides and overrides['mode'] != self.mode:
            self.pending_mode = overrides['mode']
        return accept()

    # --- targets -----------------------------------------------------------------------
    def _ik(self, pose) -> np.ndarray:
        seed_sign = 1.0
        if self.pd.reference is not None:
            seed_sign = 1.0 if self.pd.reference[1] >= 0.0 else -1.0
        return self.model.inverse_kinematics(np.asarray(pose, float), elbow_sign=seed_sign)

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
        try:
            target = self._ik(pose)
        except RobotModelError as error:
            if self.mode == 'pd':
                self._reject(f'attractor unreachable: {error}')
                return
            target = None     # fine for an attractor (e.g. below a surface), not for pd
        stamp_ns = stamp_to_ns(msg.header.stamp)
        self.pending_targets.append((stamp_ns, pose, target))
        self.track.push(stamp_ns, 'pose', pose, now_ns=self.now_ns)

    def _on_attractor_velocity(self, msg: TwistStamped) -> None:
        twist = msg.twist
        values = [twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.z]
        if not all_finite(values):
            self._reject('non-finite attractor velocity')
            return
        self.track.push(stamp_to_ns(msg.header.stamp), 'velocity', np.array(values),
                        now_ns=self.now_ns)

    def _on_force_command(self, msg: WrenchStamped) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        values = np.array([f.x, f.y, f.z, t.z])
        if np.any(np.isinf(values)):
            self._reject('infinite force command (NaN releases an axis)')
            return
        selection = np.isfinite(values)
        self.track.push(stamp_to_ns(msg.header.stamp), 'force',
                        ForceOverride(selection, np.where(selection, values, 0.0)),
                        now_ns=self.now_ns)

    def _on_joint_target(self, msg: JointState) -> None:
        target = arm_values(msg.name, msg.position)
        if target is None:
            self._reject('joint target needs finite positions of joint1..joint4')
            return
        if not self.model.within_limits(target):
            self._reject(f'joint target {np.round(target, 4).tolist()} outside the limits')
            return
        stamp_ns = stamp_to_ns(msg.header.stamp)
        pose = self.model.forward_kinematics(target)
        self.pending_targets.append((stamp_ns, pose, target))
        self.track.push(stamp_ns, 'pose', pose, now_ns=self.now_ns)

    def _on_enable(self, request, response):
        """Disable: zero effort from the next cycle (thesis ACCEPT); enable: hold, bumpless."""
        if request.data != self.enabled:
            self.pending_enable = bool(request.data)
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
        if self.mode != 'pd' and self.last_wrench_ns is not None \
                and stamp_ns - self.last_wrench_ns > STALE_WRENCH_NS:
            # No wrench for too long (realtime): answer from the joints alone, in safe hold.
            self.stale_cycles += 1
            self._on_step(stamp_ns, {'joints': joints, 'wrench': np.zeros(4)}, stale=True)
            return
        self.sync.put('joints', stamp_ns, joints)

    def _on_wrench(self, data: bytes) -> None:
        fast = self.wrench_layout.decode(data)
        if fast is not None:
            stamp_ns, wrench, frame = fast[0], fast[1]['wrench'], 'base_link'
        else:
            msg = deserialize_message(data, WrenchStamped)
            f, t = msg.wrench.force, msg.wrench.torque
            stamp_ns, frame = stamp_to_ns(msg.header.stamp), msg.header.frame_id
            wrench = np.array([f.x, f.y, f.z, t.x, t.y, t.z])
        self.sensor_tared = frame != UNTARED_FRAME
        if np.isfinite(wrench).all():
            self.last_wrench = wrench[[0, 1, 2, 5]].copy()
        else:
            self._reject('non-finite wrench (the last valid one is held)')
        self.last_wrench_ns = stamp_ns
        self.sync.put('wrench', stamp_ns, self.last_wrench)

    def _on_step(self, stamp_ns: int, inputs: dict, stale: bool = False) -> None:
        q, qd = inputs['joints']['position'], inputs['joints']['velocity']
        if stamp_ns < self.now_ns:
            # Sim time went back: adept_sim was reset. Restart at the robot, forget the
            # commands of the old timeline.
            self.get_logger().info('sim time went back (simulator reset): holding at the robot')
            self.track = AttractorTrack()
            self.pending_targets = []
            self.admittance.reset(q)
            self.pd.reset(q)
        self.now_ns = stamp_ns
        self._apply_pending(q, stamp_ns)
        due = [t for t in self.pending_targets if t[0] <= stamp_ns]
        if due:
            joint_target = due[-1][2]
            if joint_target is not None:
                self.pd.set_target(joint_target)
            self.pending_targets = [t for t in self.pending_targets if t[0] > stamp_ns]
        self.attractor, attractor_velocity, override = self.track.at(stamp_ns)
        if not self.enabled:
            self._publish_command(stamp_ns, np.zeros(4), q)
            return
        hold = self.mode != 'pd' and (stale or not self.sensor_tared)
        if self.safe_hold != hold:
            self.safe_hold = hold
            self.get_logger().warning('safe hold: sensor stale or not tared; model frozen at '
                                      'the robot, attractor ignored' if hold else
                                      'safe hold released: fresh, tared sensor data')
        if self.mode == 'pd':
            tau_joint, friction_ff = self.pd.update(q, qd), None
            state = self.pd.reference
        elif hold:
            self.admittance.reset(q)                  # the model stays on the robot
            tau_joint, friction_ff = -self.admittance.gains.kv * qd, None
            state = q
        else:
            tau_joint, friction_ff, info = self.admittance.update(
                q, qd, self.attractor, attractor_velocity, inputs['wrench'], override)
            self.distance_clamps += info.distance_clamped
            self.wrench_clamps += info.wrench_clamped
            state = self.admittance.theta
            self.virtual_pub.publish(self.virtual_layout.encode(
                stamp_ns, wrench=[info.f_vir[0], info.f_vir[1], info.f_vir[2], 0.0, 0.0,
                                  info.f_vir[3]]))
        command = actuator_command(tau_joint, self.model.coupling, self.ident,
                                   friction_ff=friction_ff)
        if np.any(np.abs(command) >= self.ident.command_limit):
            self.saturated_cycles += 1
        self._publish_command(stamp_ns, command, state)

    def _publish_command(self, stamp_ns: int, command: np.ndarray, state) -> None:
        self._last_command = self.command_layout.encode(stamp_ns, effort=command)
        self.cmd_pub.publish(self._last_command)
        self.state_pub.publish(self.state_layout.encode(stamp_ns, position=state))
        self.cycles += 1

    def _apply_pending(self, q: np.ndarray, stamp_ns: int) -> None:
        """Swap in new gains or a new mode between cycles; a mode switch is bumpless."""
        if self.pd.reference is None:
            self.pd.reset(q)
        if not self.track.ready:
            self.track.hold(self.model.forward_kinematics(q), stamp_ns)  # hold at the robot
        if self.pending_enable is not None:
            self.enabled, self.pending_enable = self.pending_enable, None
            if self.enabled:          # bumpless: model and attractor restart at the robot
                self.track.hold(self.model.forward_kinematics(q), stamp_ns)
                self.track.override = ForceOverride.none()
                self.admittance.reset(q)
                self.pd.reset(q)
            self.get_logger().info('enabled' if self.enabled else
                                   'disabled: zero effort until enabled')
        if self.pending_gains is not None:
            self.pd.gains, self.pending_gains = self.pending_gains, None
        if self.pending_admittance is not None:
            self.admittance.gains, self.pending_admittance = self.pending_admittance, None
        if self.pending_mode is not None:
            mode, self.pending_mode = self.pending_mode, None
            if mode == 'pd':
                self.pd.reset(q)          # holds q unless the attractor is reachable
                try:
                    self.pd.set_target(self._ik(self.track.at(stamp_ns)[0]))
                except RobotModelError:
                    pass
            else:
                self.admittance.set_mode(mode, q)
            self.mode = mode
            self.get_logger().info(f'mode {mode} (bumpless: started from the robot state)')

    def _republish(self) -> None:
        if self._last_command is not None:
            self.cmd_pub.publish(self._last_command)

    def _publish_diagnostics(self) -> None:
        level = DiagnosticStatus.WARN if self.rejected or self.safe_hold \
            else DiagnosticStatus.OK
        publish_diagnostics(self, self.diag_pub, diagnostic_status(
            self, level=level, message=f'mode {self.mode}', values={
                'mode': self.mode, 'cycles': self.cycles, 'rejected_inputs': self.rejected,
                'saturated_cycles': self.saturated_cycles,
                'distance_clamps': self.distance_clamps, 'wrench_clamps': self.wrench_clamps,
                'safe_hold': self.safe_hold, 'stale_sensor_cycles': self.stale_cycles,
                'force_override': ' '.join('x y z yaw'.split()[i] for i in
                                           np.flatnonzero(self.track.override.selection)),
                'enabled': self.enabled, 'late_commands': self.track.late,
                'target_reached': self.pd.settled}))


def main(args=None) -> None:
    """Entry point of the nac_controller executable."""
    run_node(ControllerNode, args)


if __name__ == '__main__':
    main()
