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

from adept_nac.node_common import (accept, all_finite, describe, diagnostic_status,
                                   LOCKSTEP_QOS, publish_diagnostics, refuse, run_node,
                                   stamp_to_ns, StampSync)
from adept_nac.resources import resolve
from adept_nac.robot_model import JOINT_NAMES, RobotModel
from adept_sim.ft_processing import FtConfig, FtConfigError, FtProcessor, wrench_to_base

IDENTITY6 = np.eye(6).ravel().tolist()


class FtSensorNode(Node):
    """Decoupling, bias/tare, noise, saturation, filter and base-frame transform."""

    def __init__(self, **kwargs) -> None:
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
        p('dt_s', 0.001, describe('sample period (s)', read_only=True, low=1e-4, high=0.01))
        p('seed', 0, describe('seed of the sensor noise', read_only=True, low=0,
                              high=2**31 - 1, integer=True))
        p('sensor_frame', 'jr3_sensor', describe('URDF frame of the sensor', read_only=True))
        p('urdf_file', 'urdf/adept_one.urdf', describe('robot description', read_only=True))
        self.processor = FtProcessor(self._config_from({}),
                                     seed=self.get_parameter('seed').value)
        self.model = RobotModel.from_file(resolve(self.get_parameter('urdf_file').value))
        self.sensor_frame = self.get_parameter('sensor_frame').value
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.pub = self.create_publisher(WrenchStamped, '/ft_sensor/wrench', LOCKSTEP_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.sync = StampSync(('raw', 'joints'), self._on_step)
        self.create_subscription(WrenchStamped, '/ft_sensor/raw',
                                 lambda m: self._put('raw', m), LOCKSTEP_QOS)
        self.create_subscription(JointState, '/joint_states',
                                 lambda m: self._put('joints', m), LOCKSTEP_QOS)
        self.create_service(Trigger, '/ft_sensor/tare', self._on_tare)
        self.create_timer(1.0, self._publish_diagnostics)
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
        # Swap in a processor with the new configuration, keeping bias and noise stream.
        old = self.processor
        self.processor = FtProcessor(config, seed=self.get_parameter('seed').value)
        self.processor.rng, self.processor.bias = old.rng, old.bias
        return accept()

    def _put(self, name: str, msg) -> None:
        self.sync.put(name, stamp_to_ns(msg.header.stamp), msg)

    def _on_step(self, stamp_ns: int, msgs: dict) -> None:
        raw_msg, joints = msgs['raw'], msgs['joints']
        f, t = raw_msg.wrench.force, raw_msg.wrench.torque
        raw = [f.x, f.y, f.z, t.x, t.y, t.z]
        if not all_finite(raw) or len(joints.position) != 4 or not all_finite(joints.position):
            self.rejected += 1
            self.get_logger().warning('rejected non-finite or malformed input',
                                      throttle_duration_sec=1.0)
            return
        order = [list(joints.name).index(n) for n in JOINT_NAMES] \
            if sorted(joints.name) == sorted(JOINT_NAMES) else range(4)
        q = np.array([joints.position[i] for i in order])
        wrench_sensor = self.processor.process(np.array(raw))
        rotation = self.model.frame_placement(q, self.sensor_frame).rotation
        wrench = wrench_to_base(wrench_sensor, rotation)
        out = WrenchStamped()
        out.header.stamp = raw_msg.header.stamp
        out.header.frame_id = 'base_link'
        (out.wrench.force.x, out.wrench.force.y, out.wrench.force.z,
         out.wrench.torque.x, out.wrench.torque.y, out.wrench.torque.z) = wrench.tolist()
        self.pub.publish(out)

    def _on_tare(self, request, response):
        try:
            bias = self.processor.tare()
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
        else:
            level, message = DiagnosticStatus.OK, 'ok'
        publish_diagnostics(self, self.diag_pub, diagnostic_status(
            self, level=level, message=message, values={
                'samples': processor.samples, 'saturated_samples': processor.saturation_count,
                'saturated_now': processor.saturated, 'rejected_inputs': self.rejected,
                'bias': ' '.join(f'{v:.3f}' for v in processor.bias)}))


def main(args=None) -> None:
    """Entry point of the ft_sensor executable."""
    run_node(FtSensorNode, args)


if __name__ == '__main__':
    main()
