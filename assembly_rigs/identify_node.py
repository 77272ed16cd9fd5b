"""The identify executable's node: controller parameters out, lockstep streams in.

Through ROS only: the raw mode's parameters by /nac_controller/set_parameters_atomically,
targets on /nac/joint_target, and it reads /joint_states and /joint_commands (the commands
the controller sent: all an experiment knows of the efforts).
"""

import time

from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParametersAtomically
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool

from adept_common.frames import BASE_FRAME
from adept_common.resources import share_file
from adept_common.robot import JOINT_NAMES, RobotModel
from adept_common.ros.fast_cdr import joint_state_layout, wrench_stamped_layout
from adept_common.ros.messages import decode_wrench, parse_joint_state, set_header
from adept_common.ros.node import init_quietly
from adept_common.ros.qos import LATCHED_QOS
from adept_nac.control import RawSettings
from adept_nac.identification import IdentificationError, settled

CONTROLLER_NODE = 'nac_controller'
SERVICE_TIMEOUT_S = 10.0
# Deep queues: a 1 kHz stream taken a little late must not lose samples.
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


class IdentifyNode(Node):
    """Sets the controller's raw mode, sends joint targets, keeps the streams of a window."""

    def __init__(self) -> None:
        self.stop = None
        if not rclpy.ok():
            self.stop = init_quietly()
        super().__init__('identify')
        self.model = RobotModel.from_file(share_file('urdf/adept_one.urdf'))
        self.target_pub = self.create_publisher(JointState, '/nac/joint_target', 10)
        self.hand_pub = self.create_publisher(JointState, '/adept_sim/hand_target', 10)
        self.hand_client = self.create_client(SetBool, '/adept_sim/hand')
        self.power_client = self.create_client(SetBool, '/adept_sim/motor_power')
        self.wrench_layouts = {BASE_FRAME: wrench_stamped_layout(BASE_FRAME)}
        self.parameters = self.create_client(
            SetParametersAtomically, f'/{CONTROLLER_NODE}/set_parameters_atomically')
        self.get_parameters = self.create_client(GetParameters,
                                                 f'/{CONTROLLER_NODE}/get_parameters')
        self.state_layout = joint_state_layout(JOINT_NAMES, position=4, velocity=4, effort=4)
        self.command_layout = joint_state_layout(JOINT_NAMES, position=0, velocity=0,
                                                 effort=4)
        self.create_subscription(JointState, '/joint_states', self._on_joints, STREAM_QOS,
                                 raw=True)
        self.create_subscription(JointState, '/joint_commands', self._on_command, STREAM_QOS,
                                 raw=True)
        self.create_subscription(WrenchStamped, '/ft_sensor/wrench', self._on_wrench,
                                 STREAM_QOS, raw=True)
        self.create_subscription(String, '/nac/mode', self._on_mode, LATCHED_QOS)
        self.controller_mode = None
        self.restoring = False              # putting the controller back: ignore a stop
        self.latest_stamp_ns = None
        self.latest_state = None
        self.window_start_ns = None         # keep the streams from this stamp on
        self.states = {}
        self.commands = {}
        self.wrenches = {}
        self.executor_ = EventsExecutor()
        self.executor_.add_node(self)

    # --- streams ---------------------------------------------------------------------------
    def _on_joints(self, data: bytes) -> None:
        parsed = parse_joint_state(self.state_layout, data, ('position', 'velocity'))
        if parsed is None:
            return
        stamp_ns, values = parsed
        self.latest_stamp_ns = stamp_ns
        self.latest_state = values
        if self.window_start_ns is not None and stamp_ns > self.window_start_ns:
            self.states[stamp_ns] = (values['position'].copy(), values['velocity'].copy())

    def _on_command(self, data: bytes) -> None:
        parsed = parse_joint_state(self.command_layout, data, ('effort',))
        if parsed is None:
            return
        stamp_ns, values = parsed
        if self.window_start_ns is not None and stamp_ns > self.window_start_ns:
            self.commands[stamp_ns] = values['effort'].copy()

    def _on_wrench(self, data: bytes) -> None:
        decoded = decode_wrench(self.wrench_layouts, data)
        if decoded is None:
            return
        stamp_ns, wrench, _ = decoded
        if self.window_start_ns is not None and stamp_ns > self.window_start_ns:
            self.wrenches[stamp_ns] = wrench[[0, 1, 2, 5]].copy()

    def _on_mode(self, msg: String) -> None:
        self.controller_mode = msg.data

    def spin_once(self, timeout_s: float) -> None:
        """Process pending callbacks; a stop request (Ctrl-C) raises KeyboardInterrupt."""
        if self.stop is not None and self.stop.event.is_set() and not self.restoring:
            raise KeyboardInterrupt
        self.executor_.spin_once(timeout_sec=timeout_s)

    def wait_ready(self, timeout_s: float) -> None:
        """Wait for the streams, the controller's mode and its parameter service."""
        deadline = time.monotonic() + timeout_s
        while True:
            missing = [what for what, ok in (
                ('/joint_states', self.latest_stamp_ns is not None),
                ('/nac/mode', self.controller_mode is not None),
                (f'/{CONTROLLER_NODE}/set_parameters_atomically',
                 self.parameters.service_is_ready()),
                (f'/{CONTROLLER_NODE}/get_parameters', self.get_parameters.service_is_ready()))
                if not ok]
            if not missing:
                return
            if time.monotonic() > deadline:
                raise TimeoutError(f"nothing from {', '.join(missing)} in {timeout_s:g} s "
                                   '(is the graph running, in this ROS domain?)')
            self.spin_once(0.05)

    # --- controller ------------------------------------------------------------------------
    def set_controller(self, *, mode: str, raw: RawSettings, speed: tuple) -> None:
        """Set mode, raw settings and the PD's reference speeds in one atomic request."""
        def value(v):
            if isinstance(v, str):
                return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=v)
            if isinstance(v, float):
                return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v)
            if all(isinstance(x, bool) for x in v):
                return ParameterValue(type=ParameterType.PARAMETER_BOOL_ARRAY,
                                      bool_array_value=list(v))
            return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                                  double_array_value=[float(x) for x in v])
        values = {'mode': mode, 'max_joint_velocity': tuple(float(s) for s in speed),
                  'raw_servo': raw.servo, 'raw_effort': raw.effort,
                  'raw_coulomb_ff': raw.coulomb_ff, 'raw_sine_amplitude': raw.sine_amplitude,
                  'raw_sine_frequency_hz': float(raw.sine_frequency_hz)}
        request = SetParametersAtomically.Request(parameters=[
            ParameterMsg(name=name, value=value(v)) for name, v in values.items()])
        result = self._call(self.parameters, request,
                            f'{CONTROLLER_NODE} did not answer a parameter request').result
        if not result.successful:
            raise IdentificationError(f'{CONTROLLER_NODE} refused the raw mode: '
                                      f'{result.reason}')

    def controller_parameter(self, name: str) -> list:
        """Read a double-array parameter of the controller."""
        response = self._call(self.get_parameters, GetParameters.Request(names=[name]),
                              f'{CONTROLLER_NODE} did not answer a parameter read')
        values = response.values
        if len(values) != 1 or values[0].type != ParameterType.PARAMETER_DOUBLE_ARRAY:
            raise IdentificationError(f'{CONTROLLER_NODE} has no double-array parameter '
                                      f"'{name}'")
        return list(values[0].double_array_value)

    def _call(self, client, request, timeout_message: str):
        future = client.call_async(request)
        deadline = time.monotonic() + SERVICE_TIMEOUT_S
        while not future.done():
            if time.monotonic() > deadline:
                raise IdentificationError(f'{timeout_message} in {SERVICE_TIMEOUT_S:g} s')
            self.spin_once(0.02)
        return future.result()

    def set_hand(self, hold: bool, *, what: str) -> None:
        """Have the simulator's hand hold the tool where it is, or let go."""
        self._switch(self.hand_client, hold, what)

    def set_motor_power(self, on: bool, *, what: str) -> None:
        """Switch the simulator's amplifiers on or off (off: the joints free)."""
        self._switch(self.power_client, on, what)

    def _switch(self, client, value: bool, what: str) -> None:
        deadline = time.monotonic() + SERVICE_TIMEOUT_S
        while not client.service_is_ready():
            if time.monotonic() > deadline:
                raise IdentificationError(f'{what}: {client.srv_name} is not available')
            self.spin_once(0.05)
        response = self._call(client, SetBool.Request(data=bool(value)),
                              f'{what}: {client.srv_name} did not answer')
        if not response.success:
            raise IdentificationError(f'{what}: {client.srv_name}: {response.message}')

    def send_hand_target(self, q, speed) -> None:
        """Move the held tool along the joint-space path toward q at these joint speeds."""
        msg = JointState()
        set_header(msg, 0)
        msg.name = list(JOINT_NAMES)
        msg.position = [float(v) for v in q]
        msg.velocity = [float(v) for v in speed]
        self.hand_pub.publish(msg)

    def send_joint_target(self, q) -> None:
        """Publish a joint target that takes effect at once."""
        msg = JointState()
        set_header(msg, 0)
        msg.name = list(JOINT_NAMES)
        msg.position = [float(v) for v in q]
        self.target_pub.publish(msg)

    def collect(self, start_ns: int, end_ns: int, *, timeout_s: float, what: str) -> list:
        """Rows (stamp, q, qd, command, wrench) of the steps stamped in (start_ns, end_ns]."""
        self.states, self.commands, self.wrenches = {}, {}, {}
        self.window_start_ns = start_ns
        deadline = time.monotonic() + timeout_s
        try:
            while not (self.commands and max(self.commands) >= end_ns):
                if time.monotonic() > deadline:
                    got = (max(self.commands) - start_ns) * 1e-9 if self.commands else 0.0
                    raise IdentificationError(
                        f'{what}: the graph stalled ({got:.2f} of '
                        f'{(end_ns - start_ns) * 1e-9:.2f} s of sim time in {timeout_s:g} s)')
                self.spin_once(0.05)
        finally:
            self.window_start_ns = None
        stamps = sorted(s for s in self.states if s in self.commands and s in self.wrenches
                        and s <= end_ns)
        return [(s, *self.states[s], self.commands[s], self.wrenches[s]) for s in stamps]

    def wait_settled(self, target, start_ns: int, *, min_s: float, max_s: float,
                     timeout_s: float) -> bool:
        """Wait until the robot is still at target (sim time min_s to max_s from start_ns)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            elapsed_s = (self.latest_stamp_ns - start_ns) * 1e-9
            state = self.latest_state
            if elapsed_s >= min_s and settled(state['position'], state['velocity'], target):
                return True
            if elapsed_s > max_s:
                return False
            self.spin_once(0.02)
        raise IdentificationError(f'the graph stalled while moving to {list(target)}')

    def close(self) -> None:
        """Destroy the node and shut rclpy down."""
        self.executor_.shutdown()
        self.destroy_node()
        rclpy.try_shutdown()
