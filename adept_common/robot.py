"""The robot description: joint names, the nut-and-bolt transmission, the Pinocchio model.

Shared by the plant (joint names, transmission), the sensor (flange frames), the controller
and the supervisor (kinematics).

Joint coordinates q = (q1, q2, z travel, q4): rad, rad, m, rad. Task coordinates
p = (x, y, z, yaw) of a tip frame (default the TCP at the peg tip) in base_link. Actuator
coordinates psi = (psi1, psi2, psi3, psi4): psi3 is the nut travel of motor 3 (m), psi4 the
bolt angle of motor 4 (rad). The J3/J4 nut and bolt (thesis eq. 4.6) couples them.
"""

from dataclasses import dataclass
import math
from pathlib import Path
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from adept_common.frames import SENSOR_FRAME

JOINT_NAMES = ('joint1', 'joint2', 'joint3', 'joint4')
# The home pose (rad, rad, m, rad): arm at a right angle, the tool 0.1 m down the stroke.
HOME_Q = (0.0, math.pi / 2, -0.1, 0.0)
TWO_PI = 2.0 * math.pi


class RobotModelError(ValueError):
    """The robot description is missing something this model needs."""


@dataclass(frozen=True)
class NutAndBolt:
    """The one-way J3/J4 coupling of eq. (4.6): z = psi3 + L psi4, flange angle = psi4.

    L = screw lead / 2 pi (m/rad). Rotating motor 4 with the nut held moves z by one lead per
    turn; motor 3 never turns the flange. Efforts map by the transpose (virtual work).
    """

    lead_m_per_rad: float

    @property
    def joint_from_actuator(self) -> np.ndarray:
        """The matrix A with q = A psi."""
        a = np.eye(4)
        a[2, 3] = self.lead_m_per_rad
        return a

    def joint_positions(self, psi: np.ndarray) -> np.ndarray:
        """Joint coordinates from actuator coordinates."""
        return self.joint_from_actuator @ np.asarray(psi, dtype=float)

    def actuator_positions(self, q: np.ndarray) -> np.ndarray:
        """Actuator coordinates from joint coordinates (also valid for velocities)."""
        psi = np.array(q, dtype=float)
        psi[2] = psi[2] - self.lead_m_per_rad * psi[3]
        return psi

    def actuator_efforts(self, tau_joint: np.ndarray) -> np.ndarray:
        """Actuator efforts tau_psi = A^T tau_q that produce the joint efforts tau_q."""
        tau = np.array(tau_joint, dtype=float)
        tau[3] = tau[3] + self.lead_m_per_rad * tau[2]
        return tau

    def joint_efforts(self, tau_actuator: np.ndarray) -> np.ndarray:
        """Joint efforts tau_q = A^-T tau_psi produced by the actuator efforts."""
        tau = np.array(tau_actuator, dtype=float)
        tau[3] = tau[3] - self.lead_m_per_rad * tau[2]
        return tau


@dataclass(frozen=True)
class Transmission:
    """What the URDF's nut_and_bolt transmission element declares."""

    coupling: NutAndBolt
    rotor_joint: str


def parse_transmission(urdf_xml: str) -> Transmission:
    """Read the nut-and-bolt screw lead and the motor-3 rotor joint from the URDF."""
    root = ET.fromstring(urdf_xml)
    for element in root.findall('transmission'):
        if element.findtext('type', '').endswith('NutAndBolt'):
            lead_text = element.findtext('screw_lead_m_per_rev')
            rotor = element.findtext('rotor_joint')
            if lead_text is None or rotor is None:
                raise RobotModelError('nut_and_bolt transmission needs screw_lead_m_per_rev '
                                      'and rotor_joint')
            lead = float(lead_text)
            if not lead > 0.0:
                raise RobotModelError(f'screw lead must be positive, got {lead}')
            return Transmission(NutAndBolt(lead / TWO_PI), rotor.strip())
    raise RobotModelError('the URDF has no force_guided_assembly/NutAndBolt transmission')


class RobotModel:
    """Pinocchio model of the four arm joints; every joint below them is held rigid.

    The motor-3 rotor turns with the nut travel psi3 = z - L q4 (theta = psi3 / L), so its
    spin inertia I_r adds (I_r / L^2) (z' - L q4')^2 / 2 to the kinetic energy: I_r / L^2
    on z (the reflected motor inertia of thesis 3.3.2), I_r on q4 and -I_r / L between
    them. RCC joints are held at zero: the RCC belongs to the environment (thesis ch. 2).
    """

    def __init__(self, urdf_xml: str, *, tip_frame: str = 'tcp') -> None:
        full = pin.buildModelFromXML(urdf_xml)
        self.transmission = parse_transmission(urdf_xml)
        self.coupling = self.transmission.coupling
        for name in JOINT_NAMES + (self.transmission.rotor_joint,):
            if not full.existJointName(name):
                raise RobotModelError(f"the URDF has no joint '{name}'")
        rotor_id = full.getJointId(self.transmission.rotor_joint)
        rotor_inertia = full.inertias[rotor_id].inertia
        axis = np.array(_joint_axis(urdf_xml, self.transmission.rotor_joint))
        self.rotor_inertia_kgm2 = float(axis @ rotor_inertia @ axis)
        locked = [jid for jid in range(1, full.njoints) if full.names[jid] not in JOINT_NAMES]
        self.model = pin.buildReducedModel(full, locked, pin.neutral(full))
        if tuple(self.model.names[1:]) != JOINT_NAMES:
            raise RobotModelError(f'unexpected joint order {list(self.model.names[1:])}')
        lead = self.coupling.lead_m_per_rad
        row = np.array([0.0, 0.0, 1.0 / lead, -1.0])       # d theta / dq
        self._rotor_inertia = self.rotor_inertia_kgm2 * np.outer(row, row)
        self.data = self.model.createData()
        if not self.model.existFrame(tip_frame):
            raise RobotModelError(f"the URDF has no frame '{tip_frame}'")
        self.tip_frame = tip_frame
        self.tip_id = self.model.getFrameId(tip_frame)
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self.effort_limit = self.model.effortLimit.copy()
        # Constants of the closed-form inverse kinematics, read from the model at q = 0.
        placements = self.model.jointPlacements
        self.l1_m = float(np.linalg.norm(placements[2].translation[:2]))
        self.l2_m = float(np.linalg.norm(placements[3].translation[:2]))
        zero_tip = self.frame_placement(np.zeros(4), tip_frame)
        self.tip_z0_m = float(zero_tip.translation[2])
        self.tip_yaw0 = float(_yaw(zero_tip.rotation))
        # Every joint axis is vertical: the tool point hangs this far below the sensor.
        self.sensor_above_tip_m = float(
            self.frame_placement(np.zeros(4), SENSOR_FRAME).translation[2]) - self.tip_z0_m

    @classmethod
    def from_file(cls, path: Path, **kwargs) -> 'RobotModel':
        """Load the model from a URDF file."""
        return cls(Path(path).read_text(), **kwargs)

    def frame_placement(self, q: np.ndarray, frame: str) -> pin.SE3:
        """Placement T_base_frame of a frame of the reduced model."""
        if not self.model.existFrame(frame):
            raise RobotModelError(f"no frame '{frame}'")
        fid = self.model.getFrameId(frame)
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[fid].copy()

    def flange_frame_yaw_offset(self, frame: str) -> float:
        """Yaw of a frame carried by joint4 at q = 0; its yaw is then q1 + q2 + q4 + offset.

        Every joint axis of the SCARA is vertical, so frames below the flange only turn about
        z: this replaces a forward-kinematics pass by a sum (the sensor's hot path).
        """
        if not self.model.existFrame(frame):
            raise RobotModelError(f"no frame '{frame}'")
        if self.model.frames[self.model.getFrameId(frame)].parentJoint != len(JOINT_NAMES):
            raise RobotModelError(f"frame '{frame}' does not turn with joint4")
        return float(_yaw(self.frame_placement(np.zeros(4), frame).rotation))

    def tool_tilt(self, wrench: np.ndarray) -> np.ndarray:
        """Return (Mx, My) about the tool point of a base-axes wrench about the sensor.

        m_tool = m_sensor - r x f with r = (0, 0, -sensor_above_tip_m): the tool hangs
        straight below the sensor (the RCC at rest). Mz is the same about both points.
        """
        h = self.sensor_above_tip_m
        return np.array([wrench[3] - h * wrench[1], wrench[4] + h * wrench[0]])

    def forward_kinematics(self, q: np.ndarray) -> np.ndarray:
        """Task pose (x, y, z, yaw) of the tip frame; yaw is continuous (not wrapped)."""
        q = np.asarray(q, dtype=float)
        pin.framesForwardKinematics(self.model, self.data, q)
        position = self.data.oMf[self.tip_id].translation
        yaw = self.tip_yaw0 + q[0] + q[1] + q[3]
        return np.array([position[0], position[1], position[2], yaw])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Return the 4x4 Jacobian d(x, y, z, yaw)/dq of the tip frame."""
        q = np.asarray(q, dtype=float)
        full = pin.computeFrameJacobian(self.model, self.data, q, self.tip_id,
                                        pin.LOCAL_WORLD_ALIGNED)
        return full[[0, 1, 2, 5], :]

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """Return the symmetric joint-space inertia H(q), reflected rotor inertia included."""
        h = pin.crba(self.model, self.data, np.asarray(q, dtype=float))
        return np.triu(h) + np.triu(h, 1).T + self._rotor_inertia

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Return the joint efforts that hold the arm up (from the URDF's masses)."""
        return pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, dtype=float))

    def within_limits(self, q: np.ndarray) -> bool:
        """Whether q lies inside the joint limits."""
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.lower - 1e-12) and np.all(q <= self.upper + 1e-12))

    def clamp_to_workspace(self, pose: np.ndarray, *, margin_m: float = 0.2,
                           yaw_limit: float = 2.0 * TWO_PI) -> tuple:
        """Return (pose, clamped): a pose far outside the workspace moved back to its edge.

        An attractor may lie somewhat outside what the robot reaches (below a surface: the
        spring presses); one more than margin_m beyond the reach (l1 + l2) or joint 3's z
        travel, or turned beyond +-yaw_limit, is absurd (1e9 m) and is moved to that bound.
        With a margin above the controller's max_distance, clamping never changes a command
        that the spring's distance clamp would not already have limited.
        """
        pose = np.array(pose, dtype=float)
        clamped = False
        r = math.hypot(pose[0], pose[1])
        r_max = self.l1_m + self.l2_m + margin_m
        if r > r_max:
            clamped = True
            pose[:2] *= r_max / r
        z_low = self.tip_z0_m + self.lower[2] - margin_m
        z_high = self.tip_z0_m + self.upper[2] + margin_m
        if not z_low <= pose[2] <= z_high:
            clamped = True
            pose[2] = min(max(pose[2], z_low), z_high)
        if abs(pose[3]) > yaw_limit:
            clamped = True
            pose[3] = math.copysign(yaw_limit, pose[3])
        return pose, clamped

    def inverse_kinematics(self, pose: np.ndarray, *, elbow_sign: float = 1.0) -> np.ndarray:
        """Closed-form SCARA inverse kinematics of the tip pose (x, y, z, yaw).

        elbow_sign picks the elbow (sign of q2). Raises RobotModelError when the pose is out
        of reach or outside the joint limits.
        """
        x, y, z, yaw = (float(v) for v in pose)
        r2 = x * x + y * y
        cos_q2 = (r2 - self.l1_m ** 2 - self.l2_m ** 2) / (2.0 * self.l1_m * self.l2_m)
        if not -1.0 <= cos_q2 <= 1.0:
            raise RobotModelError(f'pose ({x:.4f}, {y:.4f}) m is out of reach')
        q2 = math.copysign(math.acos(cos_q2), elbow_sign if elbow_sign != 0 else 1.0)
        q1 = math.atan2(y, x) - math.atan2(self.l2_m * math.sin(q2),
                                           self.l1_m + self.l2_m * math.cos(q2))
        q3 = z - self.tip_z0_m
        q4 = yaw - self.tip_yaw0 - q1 - q2
        q = np.array([q1, q2, q3, q4])
        # Wrap the revolute joints into their limits where a 2 pi shift allows it.
        for i in (0, 1, 3):
            while q[i] > self.upper[i] and q[i] - TWO_PI >= self.lower[i]:
                q[i] -= TWO_PI
            while q[i] < self.lower[i] and q[i] + TWO_PI <= self.upper[i]:
                q[i] += TWO_PI
        if not self.within_limits(q):
            raise RobotModelError(f'pose {np.round(pose, 4).tolist()} needs joints '
                                  f'{np.round(q, 4).tolist()} outside the limits')
        return q


def _yaw(rotation: np.ndarray) -> float:
    return math.atan2(rotation[1, 0], rotation[0, 0])


def _joint_axis(urdf_xml: str, joint: str) -> tuple:
    root = ET.fromstring(urdf_xml)
    for element in root.findall('joint'):
        if element.get('name') == joint:
            axis = element.find('axis')
            text = axis.get('xyz') if axis is not None else '1 0 0'
            return tuple(float(v) for v in text.split())
    raise RobotModelError(f"the URDF has no joint '{joint}'")
