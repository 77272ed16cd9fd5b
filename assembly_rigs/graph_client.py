"""A small client node for scripts and tests: sends targets, watches state and health."""

import json
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
import numpy as np
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from adept_common.resources import share_file
from adept_common.robot import RobotModel
from adept_common.ros.messages import arm_values, set_header, set_yaw, stamp_to_ns
from adept_common.ros.qos import COMPLETE_READER_QOS, LATCHED_QOS, LOCKSTEP_QOS


class GraphClient(Node):
    """Publishes /nac/attractor, records /joint_states, keeps the latest /diagnostics."""

    def __init__(self, *, record_joint_states: bool = False,
                 lockstep_topics: bool = True) -> None:
        if not rclpy.ok():
            rclpy.init()
        super().__init__('graph_client')
        self.model = RobotModel.from_file(share_file('urdf/adept_one.urdf'))
        self.attractor_pub = self.create_publisher(PoseStamped, '/nac/attractor', 10)
        self.command_pub = self.create_publisher(JointState, '/joint_commands', LOCKSTEP_QOS)
        if lockstep_topics:          # 1 kHz each: a load on the graph, leave out if unused
            self.create_subscription(JointState, '/joint_states', self._on_joints,
                                     COMPLETE_READER_QOS)     # recorded: none may be lost
            self.create_subscription(WrenchStamped, '/ft_sensor/wrench', self._on_wrench,
                                     LOCKSTEP_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)
        latched = LATCHED_QOS
        self.create_subscription(String, '/assembly/result', self._on_result, latched)
        self.create_subscription(String, '/assembly/state', self._on_state, latched)
        self.create_subscription(String, '/assembly/events', self._on_event, 100)
        self.create_subscription(String, '/scene/task', self._on_task, latched)
        self.create_subscription(String, '/nac/mode', self._on_mode, latched)
        self.controller_mode = None
        self.result = None
        self.assembly_state = None
        self.events = []
        self.task = None
        self.wrench = None
        self.record = record_joint_states
        self.trajectory = {}
        self.joint_state = None
        self.stamp_ns = None
        self.diagnostics = {}
        self.diagnostic_times = {}       # status name -> wall time of its last report
        self._service_clients = {}       # (type, name) -> client, kept across calls
        self.executor_ = EventsExecutor()
        self.executor_.add_node(self)

    def _on_joints(self, msg: JointState) -> None:
        position = arm_values(msg.name, msg.position)
        velocity = arm_values(msg.name, msg.velocity)
        if position is None or velocity is None:
            return
        self.joint_state = (position, velocity)
        self.stamp_ns = stamp_to_ns(msg.header.stamp)
        if self.record:
            self.trajectory[self.stamp_ns] = tuple(position.tolist())

    def _on_wrench(self, msg: WrenchStamped) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        self.wrench = np.array([f.x, f.y, f.z, t.x, t.y, t.z])

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.diagnostic_times[status.name] = time.monotonic()
            self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}
            self.diagnostics[status.name]['_message'] = status.message

    def _json(self, topic: str, text: str):
        try:
            return json.loads(text)
        except ValueError:
            self.get_logger().warning(f'{topic}: not JSON: {text[:60]!r}')
            return None

    def _on_result(self, msg: String) -> None:
        self.result = self._json('/assembly/result', msg.data)

    def _on_state(self, msg: String) -> None:
        self.assembly_state = msg.data

    def _on_event(self, msg: String) -> None:
        event = self._json('/assembly/events', msg.data)
        if event is not None:
            self.events.append(event)

    def _on_mode(self, msg: String) -> None:
        self.controller_mode = msg.data

    def _on_task(self, msg: String) -> None:
        self.task = self._json('/scene/task', msg.data)

    def call(self, name: str, request=None, *, timeout_s: float = 10.0):
        """Call a Trigger (or, with a SetBool request, SetBool) service; return the response.

        The service client is made on the first call to a name and kept: a client made anew
        per call can lose the answer to its first request (the server's response writer may
        not have matched its reader yet, which service_is_ready() does not tell).
        Raises TimeoutError when the service is not there or does not answer in time.
        """
        kind = SetBool if isinstance(request, SetBool.Request) else Trigger
        client = self._service_clients.get((kind, name))
        if client is None:
            client = self._service_clients[(kind, name)] = self.create_client(kind, name)
        deadline = time.monotonic() + timeout_s
        while not client.service_is_ready():
            if time.monotonic() > deadline:
                raise TimeoutError(f'service {name} is not available')
            self.spin_once(0.05)
        future = client.call_async(request or kind.Request())
        while not future.done():
            if time.monotonic() > deadline:
                client.remove_pending_request(future)
                raise TimeoutError(f'service {name} did not answer in {timeout_s:g} s')
            self.spin_once(0.05)
        return future.result()

    def spin_once(self, timeout_s: float) -> None:
        """Process pending callbacks."""
        self.executor_.spin_once(timeout_sec=timeout_s)

    def tip_pose(self) -> np.ndarray:
        """Return the current (x, y, z, yaw) of the TCP from the latest joint state."""
        return self.model.forward_kinematics(self.joint_state[0])

    def send_attractor(self, pose, *, stamp_ns: int = 0) -> None:
        """Publish a Cartesian target (x, y, z, yaw); stamp 0 takes effect at once."""
        msg = PoseStamped()
        set_header(msg, stamp_ns)
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = map(float, pose[:3])
        set_yaw(msg.pose.orientation, float(pose[3]))
        self.attractor_pub.publish(msg)

    def close(self) -> None:
        """Destroy the node and shut rclpy down."""
        self.executor_.shutdown()
        self.destroy_node()
        rclpy.try_shutdown()
