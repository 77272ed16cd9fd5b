"""ft_sensor: the JR3 and its board as a node.

/ft_sensor/raw (sensor frame, gauges) + /joint_states -> /ft_sensor/wrench (calibrated,
tared, filtered, base-frame axes, moments about the sensor origin). Saturation of the
horizontal forces (near 85 N, thesis 3.1.2) is flagged on /diagnostics.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from adept_common.frames import BASE_FRAME, SENSOR_FRAME, UNTARED_FRAME
from adept_common.resources import resolve
from adept_common.robot import JOINT_NAMES, RobotModel
from adept_common.ros.fast_cdr import joint_state_layout, wrench_stamped_layout
from adept_common.ros.intra_process import lockstep_publisher, lockstep_subscription
from adept_common.ros.messages import parse_joint_state, parse_wrench
from adept_common.ros.node import (accept, describe, diagnostic_status, publish_diagnostics,
                                   refuse, run_node, STOP_GIVE_UP_S, wall_timer)
from adept_common.stamp_sync import StampSync
from adept_sim.ft_processing import (FtConfig, FtConfigError, FtProcessor, rotation_z,
                                     wrench_to_base)

IDENTITY6 = np.eye(6).ravel().tolist()


class FtSensorNode(Node):
    """Decoupling, bias/tare, noise, saturation, filter and base-frame transform."""

    def __init__(self, *, intra_process=None, **kwargs) -> None:
        super().__init__('ft_sensor', **kwargs)
        p = self.declare_parameter
        p('decoupling_matrix', IDENTITY6, describe('6x6 vendor decoupling matrix, row-major'))
        p('noise_std', [0.3, 0.3, 0.3, 0.01, 0.01, 0.01],
          describe('Gaussian noise per gauge channel (N, N m)'))
        p('cutoff_hz', 60.0, describe('low-pass cut-off (Hz)', low=0.1, high=499.0))
        p('saturation_force_n', 85.0, describe('horizontal force saturation (N)', low=1.0,
                                               high=1000.0))
        p('tare_samples', 50, describe('samples averaged by /ft_sensor/tare', low=1,
                                       high=10000, integer=True))
        p('tare_max_change_n', 5.0, describe('/ft_sensor/tare refuses when the bias would '
                                             'change by more (N): the sensor is loaded',
                                             low=0.1, high=500.0))
        p('tare_max_change_nm', 0.5, describe('/ft_sensor/tare: the same for the moment (N m)',
                                              low=0.01, high=50.0))
        p('tare_at_start', True, describe('tare once the first tare_samples have arrived '
                                          '(the tool weight is not a contact force)',
                                          read_only=True))
        p('dt_s', 0.001, describe('sample period (s)', read_only=True, low=1e-4, high=0.01))
        p('seed', 0, describe('the trial seed: draws the sensor noise (its own stream)',
                              read_only=True, low=0, high=2**31 - 1, integer=True))
        p('sensor_frame', SENSOR_FRAME, describe('URDF frame of the sensor', read_only=True))
        p('urdf_file', 'urdf/adept_one.urdf', describe('robot description', read_only=True))
        self.processor = FtProcessor(self._config_from({}),
                                     seed=self.get_parameter('seed').value)
        self.model = RobotModel.from_file(resolve(self.get_parameter('urdf_file').value))
        self.sensor_yaw_offset = self.model.flange_frame_yaw_offset(
            self.get_parameter('sensor_frame').value)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.pub = lockstep_publisher(self, WrenchStamped, '/ft_sensor/wrench', intra_process)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.sync = StampSync(('raw', 'joints'), self._on_step, repeat=self._republish)
        self._last_out = None
        self.tare_pending = self.get_parameter('tare_at_start').value
        # Lockstep traffic as CDR bytes in fixed layouts (adept_common.ros.fast_cdr).
        self.raw_layout = wrench_stamped_layout(SENSOR_FRAME)
        self.joint_layout = joint_state_layout(JOINT_NAMES, position=4, velocity=4, effort=4)
        self.out_layout = wrench_stamped_layout(BASE_FRAME)
        # Before the start-up tare the output is zero and says so in its frame id.
        self.untared_layout = wrench_stamped_layout(UNTARED_FRAME)
        lockstep_subscription(self, WrenchStamped, '/ft_sensor/raw', self._on_raw,
                              intra_process)
        lockstep_subscription(self, JointState, '/joint_states', self._on_joints, intra_process)
        self.create_service(Trigger, '/ft_sensor/tare', self._on_tare)
        wall_timer(self, 1.0, self._publish_diagnostics)
        self.rejected = 0
        self.saturation_reported = 0

    def _config_from(self, overrides: dict) -> FtConfig:
        def value(name):
            return overrides.get(name, self.get_parameter(name).value)
        decoupling = np.asarray(value('decoupling_matrix'), float)
        if decoupling.size == 36:
            decoupling = decoupling.reshape(6, 6)
        return FtConfig(decoupling=decoupling,
                        noise_std=np.asarray(value('noise_std'), float),
                        cutoff_hz=float(value('cutoff_hz')), dt_s=float(value('dt_s')),
                        saturation_force_n=float(value('saturation_force_n')),
                        tare_samples=int(value('tare_samples')))

    def _on_set_parameters(self, params):
        overrides = {p.name: p.value for p in params}
        try:
            config = self._config_from(overrides)
        except (FtConfigError, ValueError) as error:
            return refuse(str(error))
        self.processor.reconfigure(config)
        return accept()

    def _reject(self) -> None:
        self.rejected += 1
        self.get_logger().warning('rejected non-finite or malformed input',
                                  throttle_duration_sec=1.0)

    def _on_raw(self, data: bytes) -> None:
        parsed = parse_wrench(self.raw_layout, data)
        if parsed is None:
            self._reject()
            return
        self.sync.put('raw', parsed[0], parsed[1])

    def _on_joints(self, data: bytes) -> None:
        parsed = parse_joint_state(self.joint_layout, data, ('position',))
        if parsed is None:
            self._reject()
            return
        self.sync.put('joints', parsed[0], parsed[1]['position'])

    def _on_step(self, stamp_ns: int, inputs: dict) -> None:
        q = inputs['joints']
        wrench_sensor = self.processor.process(inputs['raw'])
        if self.tare_pending:
            # Until the start-up tare the output is zero in frame 'untared': a controller acting
            # on the tool's weight or moving the robot would spoil the tare (it holds instead).
            if self.processor.samples >= self.processor.config.tare_samples:
                self.processor.tare()
                self.tare_pending = False
                self.get_logger().info('tared at start: bias '
                                       + ' '.join(f'{v:.3f}' for v in self.processor.bias))
            self._last_out = self.untared_layout.encode(stamp_ns, wrench=np.zeros(6))
            self.pub.publish(self._last_out)
            return
        rotation = rotation_z(q[0] + q[1] + q[3] + self.sensor_yaw_offset)
        self._last_out = self.out_layout.encode(
            stamp_ns, wrench=wrench_to_base(wrench_sensor, rotation))
        self.pub.publish(self._last_out)

    def _republish(self) -> None:
        if self._last_out is not None:
            self.pub.publish(self._last_out)

    def _on_tare(self, request, response):
        try:
            bias = self.processor.tare(self.get_parameter('tare_max_change_n').value,
                                       self.get_parameter('tare_max_change_nm').value)
        except FtConfigError as error:
            response.success = False
            response.message = str(error)
            return response
        response.success = True
        response.message = 'bias ' + ' '.join(f'{v:.3f}' for v in bias)
        return response

    def _publish_diagnostics(self) -> None:
        processor = self.processor
        new = processor.saturation_count - self.saturation_reported
        self.saturation_reported = processor.saturation_count
        if new:
            level, message = DiagnosticStatus.WARN, f'horizontal force saturated ({new} samples)'
        elif processor.samples == 0:
            level, message = DiagnosticStatus.WARN, 'no raw data yet'
        elif self.tare_pending:
            level, message = DiagnosticStatus.WARN, 'waiting for the start-up tare'
        else:
            level, message = DiagnosticStatus.OK, 'ok'
        publish_diagnostics(self, self.diag_pub, diagnostic_status(
            self, level=level, message=message, values={
                'samples': processor.samples, 'saturated_samples': processor.saturation_count,
                'saturated_now': processor.saturated, 'rejected_inputs': self.rejected,
                'bias': ' '.join(f'{v:.3f}' for v in processor.bias)}))


def main(args=None) -> None:
    """Entry point of the ft_sensor executable."""
    run_node(FtSensorNode, args, name='ft_sensor', give_up_after_s=STOP_GIVE_UP_S)


if __name__ == '__main__':
    main()
