"""A small client node for scripts and tests: sends targets, watches state and health."""

import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
import numpy as np
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from adept_nac.node_common import arm_values, LOCKSTEP_QOS, stamp_to_ns
from adept_nac.resources import share_file
from adept_nac.robot_model import RobotModel


class GraphClient(Node):
    """Publishes /nac/attractor, records /joint_states, keeps the latest /diagnostics."""

    def __init__(self, *, record_joint_states: bool = False) -> None:
        if not rclpy.ok():
            rclpy.init()
        super().__init__('graph_client')
        self.model = RobotModel.from_file(share_file('urdf/adept_one.urdf'))
        self.attractor_pub = self.create_publisher(PoseStamped, '/nac/attractor', 10)
        self.command_pub = self.create_publisher(JointState, '/joint_commands', LOCKSTEP_QOS)
        self.create_subscription(JointState, '/joint_states', self._on_joints, LOCKSTEP_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)
        self.create_subscription(WrenchStamped, '/ft_sensor/wrench', self._on_wrench,
                                 LOCKSTEP_QOS)
        self.wrench = None
        self.record = record_joint_states
        self.trajectory = {}
        self.joint_state = None
        self.stamp_ns = None
        self.diagnostics = {}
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
            self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}
            self.diagnostics[status.name]['_message'] = status.message

    def spin_once(self, timeout_s: float) -> None:
        """Process pending callbacks."""
        self.executor_.spin_once(timeout_sec=timeout_s)

    def tip_pose(self) -> np.ndarray:
        """Return the current (x, y, z, yaw) of the TCP from the latest joint state."""
        return self.model.forward_kinematics(self.joint_state[0])

    def send_attractor(self, pose, *, stamp_ns: int = 0) -> None:
        """Publish a Cartesian target (x, y, z, yaw); stamp 0 takes effect at once."""
        msg = PoseStamped()
        msg.header.frame_id = 'base_link'
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 10 ** 9)
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = map(float, pose[:3])
        msg.pose.orientation.z = math.sin(pose[3] / 2.0)
        msg.pose.orientation.w = math.cos(pose[3] / 2.0)
        self.attractor_pub.publish(msg)

    def close(self) -> None:
        """Destroy the node and shut rclpy down."""
        self.executor_.shutdown()
        self.destroy_node()
        rclpy.try_shutdown()
