"""The PyBullet world of the simulated AdeptOne: arm, end-effector stack, plant non-idealities.

The world owns its PyBullet client (never the default one). Commands are actuator efforts
(motor1, motor2 in N m, motor3 nut force in N, motor4 in N m); the nut-and-bolt coupling,
the motor characteristics, saturation, friction and the gravity counterbalance are applied
here, as the real robot applies them to a torque command.
"""

from dataclasses import dataclass
import math
import os
from pathlib import Path
import tempfile

import numpy as np
import pybullet as pb

from adept_common.robot import HOME_Q, JOINT_NAMES, parse_transmission
from adept_common.small_vectors import finite_array
from adept_sim.parts import Box, Part, PEG, urdf_with_part
from adept_sim.plant import BreakawayParams, PlantConfigError, PlantParams

GRAVITY_M_S2 = 9.81
RCC_JOINTS = ('rcc_x', 'rcc_y', 'rcc_tilt_x', 'rcc_tilt_y')
SENSOR_JOINT = 'jr3_sensor_joint'
# The break-away device (thesis ch. 2): the lower end-effector (JR3, RCC, gripper, part)
# disengages below the `breakaway` link, at the joint that mounts the JR3, this far above
# the sensor's measuring plane.
BREAKAWAY_LINK = 'breakaway'
LOWER_STACK_JOINT = 'jr3_mount_joint'
SENSOR_BELOW_BREAKAWAY_M = 0.03
# The disengaged lower stack as one free body, frame at its top (the disengagement plane):
# the JR3 and RCC body, the gripper, then the part (its part frame this far down).
STACK_RADIUS_M, STACK_LENGTH_M = 0.045, 0.08
GRIPPER_HALF_M, GRIPPER_CENTRE_M = (0.045, 0.03, 0.025), -0.105
PART_FRAME_BELOW_M = 0.13
STACK_COM_M = 0.11                 # its centre of mass below its top (the tether's point)
GHOST_MASS_KG = 1e-4
TETHER_MAX_FORCE_N = 1.0e4
# Holding forces of the brake and of the RCC lock: far above any effort the arm produces.
BRAKE_EFFORT = (500.0, 500.0, 5000.0, 50.0)
RCC_LOCK_EFFORT = 5000.0
# Gear constraint stiffness (fraction of the error corrected per step, Bullet's ERP).
GEAR_ERP = 0.2
GEAR_MAX_FORCE = 1.0e5
# A released part is re-grasped only when it sits this close to the gripper's part frame.
REGRASP_DISTANCE_M = 0.005
REGRASP_ANGLE_RAD = math.radians(5.0)
# An operator's hand on the tool (robot identification, thesis 3.1): a rigid hold of the TCP
# far stronger than anything the sensor can read (85 N), so the hand never slips.
HAND_MAX_FORCE_N = 3000.0
# The part's contacts enter the solver only within this distance (Bullet's contact
# processing threshold; by default every point of the ~1.2 mm breaking distance did, and
# in a holed-layer search 40-70% of the part's points lay farther than 0.1 mm). 0.2 mm is
# 0.2 m/s for one 1 ms step, 2.5 times the part's landing speed (~80 mm/s) and 4 times its
# fastest commanded speed: a contact reached within the next step is still a (speculative)
# constraint. bench/contact_physics.py: 0.77-1.0 of the physics per step; the six-layer
# peg-in-hole bench kept its outcomes and times (README, Benchmark).
PART_CONTACT_PROCESSING_M = 2e-4


class WorldError(RuntimeError):
    """The world cannot do what was asked (bad state, bad argument)."""


@dataclass(frozen=True)
class ArmState:
    """Joint positions and velocities of the four arm joints (rad, rad, m, rad)."""

    position: np.ndarray
    velocity: np.ndarray


class AdeptWorld:
    """PyBullet simulation of the AdeptOne with the thesis' end-effector stack."""

    def __init__(self, urdf_path: Path, plant: PlantParams, *, part: Part = PEG,
                 dt_s: float = 1e-3, substeps: int = 1, solver_iterations: int = 100,
                 gui: bool = False) -> None:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            raise WorldError(f'dt_s must be positive, got {dt_s}')
        if substeps < 1:
            raise WorldError(f'substeps must be >= 1, got {substeps}')
        self.plant = plant
        self.part = part
        self.dt_s = float(dt_s)
        self.substeps = int(substeps)
        urdf_path = Path(urdf_path)
        transmission = parse_transmission(urdf_path.read_text())
        self.coupling = transmission.coupling
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self.client < 0:
            raise WorldError('could not connect to PyBullet')
        c = self.client
        pb.setGravity(0.0, 0.0, -GRAVITY_M_S2, physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=self.dt_s / self.substeps,
                                     numSolverIterations=solver_iterations,
                                     enableConeFriction=1, deterministicOverlappingPairs=1,
                                     physicsClientId=c)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        self.floor = pb.createMultiBody(0.0, plane, physicsClientId=c)
        self.robot = self._load_robot(urdf_path.read_text(), part)
        self.joint_index = {}
        self.link_index = {}
        for i in range(pb.getNumJoints(self.robot, physicsClientId=c)):
            info = pb.getJointInfo(self.robot, i, physicsClientId=c)
            self.joint_index[info[1].decode()] = i
            self.link_index[info[12].decode()] = i
            pb.setJointMotorControl2(self.robot, i, pb.VELOCITY_CONTROL, force=0.0,
                                     physicsClientId=c)
        self.arm = [self.joint_index[name] for name in JOINT_NAMES]
        self.rcc = [self.joint_index[name] for name in RCC_JOINTS]
        self.rotor = self.joint_index[transmission.rotor_joint]
        gear = pb.createConstraint(self.robot, self.arm[2], self.robot, self.rotor,
                                   pb.JOINT_GEAR, [0, 0, 1], [0, 0, 0], [0, 0, 0],
                                   physicsClientId=c)
        pb.changeConstraint(gear, gearRatio=self.coupling.lead_m_per_rad,
                            maxForce=GEAR_MAX_FORCE, erp=GEAR_ERP, physicsClientId=c)
        self.rotor_inertia_kgm2 = _spin_inertia(self.robot, self.rotor, c)
        self.sensor_joint = self.joint_index[SENSOR_JOINT]
        pb.enableJointForceTorqueSensor(self.robot, self.sensor_joint, True, physicsClientId=c)
        # Bullet reports the joint reaction about the child's centre of mass.
        self._sensor_com = tuple(float(x) for x in pb.getDynamicsInfo(
            self.robot, self.sensor_joint, physicsClientId=c)[3])
        self._wrench = None                 # sensor_wrench's read of the current step
        self.part_link = self.link_index['part']
        self.tcp_link = self.link_index['tcp']
        self._part_dynamics = pb.getDynamicsInfo(self.robot, self.part_link, physicsClientId=c)
        self._part_friction = part.friction
        self._part_contact(self.robot, self.part_link)
        moving_mass = sum(pb.getDynamicsInfo(self.robot, i, physicsClientId=c)[0]
                          for i in self._links_below(self.arm[2]))
        # The counterbalance makes the J3 gravity load the plant's value (thesis: 51 N).
        self.counterbalance_n = moving_mass * GRAVITY_M_S2 - plant.gravity_load_j3_n
        self.breakaway_link = self.link_index[BREAKAWAY_LINK]
        self._lower_stack = self._links_below(self.joint_index[LOWER_STACK_JOINT])
        self.breakaway_limits = plant.breakaway
        self.breakaway_tripped = None     # None, or the load that tripped it (a dict)
        self.breakaway_peak = np.zeros(2)  # largest tangential force (N), bending moment (N m)
        self.breakaway_trips = 0
        self._breakaway_over_steps = 0    # consecutive steps above a trip load
        self._breakaway = None            # (free body, tether constraint, saved link masses)
        self.step_count = 0
        self.braked = False
        self.powered = True
        self.rcc_locked = plant.rcc.locked_at_start
        self._rcc_motors_locked = None          # what the RCC joint motors are set to
        rcc = plant.rcc
        self._rcc_stiffness = [rcc.lateral_stiffness_n_per_m] * 2 \
            + [rcc.tilt_stiffness_nm_per_rad] * 2
        self._rcc_damping = [rcc.lateral_damping_n_s_per_m] * 2 \
            + [rcc.tilt_damping_nm_s_per_rad] * 2
        self.grasped = True
        self.free_part = None
        # Collision group and mask of the part (a fixture narrows them to what it may touch).
        self.part_collision = (1, 0xFFFF)
        self._z_friction_prev_n = 0.0
        self._velocity_prev = None        # the arm's velocities one substep back
        self._external = None
        self._step_hooks = []
        self.hand = None                  # the hand's fixed constraint on the TCP, if held
        self.last_output = np.zeros(4)
        self.reset()

    def _load_robot(self, urdf_xml: str, part: Part) -> int:
        """Load the robot description with `part` as its part link (a temporary URDF)."""
        handle, path = tempfile.mkstemp(prefix='fga_robot_', suffix='.urdf')
        try:
            with os.fdopen(handle, 'w') as f:
                f.write(urdf_with_part(urdf_xml, part))
            return pb.loadURDF(path, useFixedBase=True,
                               flags=pb.URDF_USE_INERTIA_FROM_FILE
                               | pb.URDF_USE_IMPLICIT_CYLINDER, physicsClientId=self.client)
        finally:
            os.unlink(path)

    def _links_below(self, joint: int) -> list:
        below = [joint]
        for i in range(pb.getNumJoints(self.robot, physicsClientId=self.client)):
            parent = pb.getJointInfo(self.robot, i, physicsClientId=self.client)[16]
            if parent in below and i not in below:
                below.append(i)
        return below

    def close(self) -> None:
        """Disconnect the world's PyBullet client."""
        if self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = None

    def reset(self, q: np.ndarray = None) -> None:
        """Put the arm at rest at q (default: the home pose), the part grasped."""
        c = self.client
        q = np.array(HOME_Q if q is None else q, dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)):
            raise WorldError('reset needs four finite joint positions')
        for index, value in zip(self.arm, q):
            pb.resetJointState(self.robot, index, value, 0.0, physicsClientId=c)
        pb.resetJointState(self.robot, self.rotor, -q[2] / self.coupling.lead_m_per_rad, 0.0,
                           physicsClientId=c)
        for index in self.rcc:
            pb.resetJointState(self.robot, index, 0.0, 0.0, physicsClientId=c)
        self._wrench = None
        self._reattach()
        self.release_hand()
        self._breakaway_over_steps = 0
        if not self.grasped:
            self._grasp_part_link()
        self.step_count = 0
        self.braked = False
        self.powered = True
        self._z_friction_prev_n = 0.0
        self._velocity_prev = None
        self._external = None
        self.last_output = np.zeros(4)

    # --- state -------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Simulated time: the step counter times the time step."""
        return self.step_count * self.dt_s

    def arm_state(self) -> ArmState:
        """Positions and velocities of joint1..joint4."""
        states = pb.getJointStates(self.robot, self.arm, physicsClientId=self.client)
        return ArmState(np.array([s[0] for s in states]), np.array([s[1] for s in states]))

    def link_pose(self, link: str) -> tuple:
        """World position and xyzw quaternion of a link frame."""
        state = pb.getLinkState(self.robot, self.link_index[link], computeForwardKinematics=1,
                                physicsClientId=self.client)
        return np.array(state[4]), np.array(state[5])

    def sensor_wrench(self) -> np.ndarray:
        """Return the true wrench (Fx, Fy, Fz, Mx, My, Mz) of the tool on the sensor.

        Sensor frame.

        Moments are about the sensor frame's origin (the JR3 measuring plane). Kept until
        the next physics step or reset: the break-away check and the published reading of
        a step share one read.
        """
        if self._wrench is None:
            self._wrench = self._read_sensor_wrench()
        return self._wrench.copy()

    def _read_sensor_wrench(self) -> np.ndarray:
        fx, fy, fz, mx, my, mz = pb.getJointState(self.robot, self.sensor_joint,
                                                  physicsClientId=self.client)[2]
        cx, cy, cz = self._sensor_com
        # -(moment + c x force), written out in floats: np.cross costs ~30 us on 3-vectors,
        # numpy scalars ~3 times what floats do (the same doubles either way).
        return np.array([-fx, -fy, -fz,
                         -(mx + cy * fz - cz * fy),
                         -(my + cz * fx - cx * fz),
                         -(mz + cx * fy - cy * fx)])

    def raw_sensor(self) -> np.ndarray:
        """Raw gauge output: crosstalk @ true wrench + bias (what the JR3 board reads)."""
        sensor = self.plant.sensor
        return sensor.crosstalk @ self.sensor_wrench() + sensor.bias

    # --- actuation ---------------------------------------------------------------------
    def set_brake(self, braked: bool) -> None:
        """Engage (safe stop: zero effort, joints held) or release the brakes."""
        self.braked = bool(braked)

    def set_motor_power(self, powered: bool) -> None:
        """Switch the amplifiers on or off (off: no output, the joints free; thesis 3.1)."""
        self.powered = bool(powered)

    def set_rcc_locked(self, locked: bool) -> None:
        """Lock the RCC (rigid) or free it (springs about its rest position)."""
        self.rcc_locked = bool(locked)

    def apply_external_force(self, force_base_n: np.ndarray, *, link: str = 'tcp') -> None:
        """Push a link (default the peg tip) with a base-frame force during the next step."""
        force = np.asarray(force_base_n, dtype=float)
        if force.shape != (3,) or not np.all(np.isfinite(force)):
            raise WorldError('an external force needs three finite components')
        if link not in self.link_index:
            raise WorldError(f"no link '{link}'")
        self._external = (force, self.link_index[link])

    def step(self, command: np.ndarray) -> None:
        """Apply the actuator effort command for one control period and advance the world."""
        command = np.asarray(command, dtype=float)
        if command.shape != (4,) or not finite_array(command):
            raise WorldError('a command needs four finite actuator efforts')
        for _ in range(self.substeps):
            self._substep(command)
        self.step_count += 1
        if self.breakaway_tripped is None:
            self._check_breakaway()

    # --- break-away device -------------------------------------------------------------
    def breakaway_load(self) -> np.ndarray:
        """Return (tangential force N, bending moment N m) through the break-away device.

        From the true sensor wrench moved up SENSOR_BELOW_BREAKAWAY_M (the JR3's own mass
        between them only adds to the axial force).
        """
        fx, fy, _, mx, my, _ = self.sensor_wrench().tolist()
        d = SENSOR_BELOW_BREAKAWAY_M
        return np.array([math.hypot(fx, fy), math.hypot(mx + d * fy, my - d * fx)])

    def set_breakaway_limits(self, tangential_force_n: float, bending_moment_nm: float) -> None:
        """Set the trip loads (the device's screws; 0 disables a criterion).

        The duration a load must last stays the plant's.
        """
        try:
            self.breakaway_limits = BreakawayParams(float(tangential_force_n),
                                                    float(bending_moment_nm),
                                                    self.breakaway_limits.duration_s)
        except PlantConfigError as error:
            raise WorldError(str(error)) from None

    def _check_breakaway(self) -> None:
        limits = self.breakaway_limits
        if not (limits.tangential_force_n or limits.bending_moment_nm):
            return
        load = self.breakaway_load()
        self.breakaway_peak = np.maximum(self.breakaway_peak, load)
        over = [(name, value, limit) for name, value, limit in (
            ('tangential force', load[0], limits.tangential_force_n),
            ('bending moment', load[1], limits.bending_moment_nm)) if limit and value > limit]
        self._breakaway_over_steps = self._breakaway_over_steps + 1 if over else 0
        if over and self._breakaway_over_steps * self.dt_s >= limits.duration_s - 1e-12:
            name, value, limit = over[0]
            unit = 'N' if name == 'tangential force' else 'N m'
            self._trip({'cause': f'{name} {value:.1f} {unit} above {limit:g} {unit}',
                        'tangential_force_n': round(float(load[0]), 2),
                        'bending_moment_nm': round(float(load[1]), 3),
                        'time_s': round(self.time_s, 3)})

    def _trip(self, detail: dict) -> None:
        """Disengage the lower stack: it becomes a free body dangling on its tether."""
        c, robot = self.client, self.robot
        top = self._lower_stack[0]
        state = pb.getLinkState(robot, top, computeLinkVelocity=1, computeForwardKinematics=1,
                                physicsClientId=c)
        masses = {i: pb.getDynamicsInfo(robot, i, physicsClientId=c)[0]
                  for i in self._lower_stack}
        shapes = [(pb.GEOM_CYLINDER, [0.0] * 3, STACK_RADIUS_M, STACK_LENGTH_M,
                   [0.0, 0.0, -STACK_LENGTH_M / 2], [0.0, 0.0, 0.0, 1.0]),
                  (pb.GEOM_BOX, list(GRIPPER_HALF_M), 0.0, 0.0, [0.0, 0.0, GRIPPER_CENTRE_M],
                   [0.0, 0.0, 0.0, 1.0])]
        if self.grasped:
            for shape in self.part.shapes:
                box = isinstance(shape, Box)
                position = [shape.position[0], shape.position[1],
                            shape.position[2] - PART_FRAME_BELOW_M]
                shapes.append((pb.GEOM_BOX if box else pb.GEOM_CYLINDER,
                               list(shape.half_extents) if box else [0.0] * 3,
                               0.0 if box else shape.radius, 0.0 if box else shape.length,
                               position, list(pb.getQuaternionFromEuler(
                                   (0.0, 0.0, shape.yaw if box else 0.0)))))
        kinds, halves, radii, lengths, positions, orientations = (list(v) for v in zip(*shapes))
        arrays = dict(shapeTypes=kinds, halfExtents=halves, radii=radii, lengths=lengths,
                      physicsClientId=c)
        collision = pb.createCollisionShapeArray(collisionFramePositions=positions,
                                                 collisionFrameOrientations=orientations,
                                                 **arrays)
        visual = pb.createVisualShapeArray(visualFramePositions=positions,
                                           visualFrameOrientations=orientations, **arrays)
        mass = sum(m for m in masses.values() if m > GHOST_MASS_KG)
        body = pb.createMultiBody(mass, collision, visual, basePosition=state[4],
                                  baseOrientation=state[5],
                                  baseInertialFramePosition=[0.0, 0.0, -STACK_COM_M],
                                  physicsClientId=c)
        pb.resetBaseVelocity(body, state[6], state[7], physicsClientId=c)
        for link in range(-1, self.breakaway_link + 1):
            pb.setCollisionFilterPair(robot, body, link, -1, 0, physicsClientId=c)
        for i in self._lower_stack:
            pb.changeDynamics(robot, i, mass=GHOST_MASS_KG, physicsClientId=c)
            pb.setCollisionFilterGroupMask(robot, i, 0, 0, physicsClientId=c)
        # Constraint frames are relative to the links' centres of mass.
        parent_com = pb.getDynamicsInfo(robot, self.breakaway_link, physicsClientId=c)[3]
        plane = np.array([0.0, 0.0, -SENSOR_BELOW_BREAKAWAY_M]) - np.array(parent_com)
        tether = pb.createConstraint(robot, self.breakaway_link, body, -1,
                                     pb.JOINT_POINT2POINT, [0.0, 0.0, 0.0], plane.tolist(),
                                     [0.0, 0.0, STACK_COM_M], physicsClientId=c)
        pb.changeConstraint(tether, maxForce=TETHER_MAX_FORCE_N, physicsClientId=c)
        self._breakaway = (body, tether, masses)
        self.breakaway_tripped = detail
        self.breakaway_trips += 1

    def _reattach(self) -> None:
        """Put a disengaged lower stack back (part of reset)."""
        if self._breakaway is None:
            return
        c = self.client
        body, tether, masses = self._breakaway
        pb.removeConstraint(tether, physicsClientId=c)
        pb.removeBody(body, physicsClientId=c)
        for i, mass in masses.items():
            if i == self.part_link:
                continue                   # the grasp below restores it
            pb.changeDynamics(self.robot, i, mass=mass, physicsClientId=c)
            pb.setCollisionFilterGroupMask(self.robot, i, 1, -1, physicsClientId=c)
        self._breakaway = None
        self.breakaway_tripped = None
        self.breakaway_peak = np.zeros(2)
        if self.grasped:
            self._grasp_part_link()

    def _substep(self, command: np.ndarray) -> None:
        c = self.client
        state = self.arm_state()
        if self.braked or not self.powered:
            output = np.zeros(4)
        else:
            output = self.plant.motor_output(command)
        self.last_output = output
        effort = self.coupling.joint_efforts(output)
        effort[2] += self.counterbalance_n
        effort[1] += self.plant.windup_j2_nm(state.position[1])
        effort += self._rotor_on_nut_travel(state.velocity)
        actuator_velocity = self.coupling.actuator_positions(state.velocity)
        if self.braked:
            targets = np.zeros(4)
            limits = np.array(BRAKE_EFFORT)
        else:
            # Friction acts on the actuators: for motor 3 on the nut travel psi3 = z - L q4,
            # so the z joint's friction motor holds dz/dt at L dq4/dt (psi3 at rest).
            targets = np.array([0.0, 0.0, self.coupling.lead_m_per_rad * state.velocity[3], 0.0])
            limits = self.plant.friction.limit(actuator_velocity)
            # The nut's friction reacts on the bolt through the screw (eq. 4.6, one step late).
            effort[3] -= self.coupling.lead_m_per_rad * self._z_friction_prev_n
        pb.setJointMotorControlArray(self.robot, self.arm, pb.VELOCITY_CONTROL,
                                     targetVelocities=targets.tolist(), forces=limits.tolist(),
                                     physicsClientId=c)
        pb.setJointMotorControlArray(self.robot, self.arm, pb.TORQUE_CONTROL,
                                     forces=effort.tolist(), physicsClientId=c)
        self._apply_rcc()
        if self._external is not None:
            force, link = self._external
            position = pb.getLinkState(self.robot, link, computeForwardKinematics=1,
                                       physicsClientId=c)[4]
            pb.applyExternalForce(self.robot, link, force.tolist(), position, pb.WORLD_FRAME,
                                  physicsClientId=c)
        for hook in self._step_hooks:
            hook()
        pb.stepSimulation(physicsClientId=c)
        self._wrench = None
        applied = pb.getJointState(self.robot, self.arm[2], physicsClientId=c)[3]
        self._z_friction_prev_n = 0.0 if self.braked else applied

    def _rotor_on_nut_travel(self, velocity: np.ndarray) -> np.ndarray:
        """Return the joint efforts that put motor 3's rotor on the nut travel psi3.

        The rotor link is geared to z (theta = -z / L: the one gear a PyBullet multibody
        solves reliably), but motor 3 turns with the nut travel psi3 = z - L q4 (eq. 4.6),
        so the true rotor angle is theta + q4. The kinetic energies differ by
        I_r (q4' theta' + q4'^2 / 2); the efforts that make up the difference,
        -(M_true - M_sim) q'', are (I_r / L) q4'' on z and (I_r / L) psi3'' on the bolt,
        from the accelerations one substep back (as the nut's friction reaction). Explicit,
        and it converges: the loop gain, the spectral radius of M_sim^-1 (M_sim - M_true)
        over (z, q4), is about 0.14 (`test_plant.py`).
        """
        previous, self._velocity_prev = self._velocity_prev, velocity
        if previous is None:
            return np.zeros(4)
        rate = self.substeps / self.dt_s
        z_acc = (float(velocity[2]) - float(previous[2])) * rate     # floats: the same doubles
        bolt_acc = (float(velocity[3]) - float(previous[3])) * rate
        lead = self.coupling.lead_m_per_rad
        k = self.rotor_inertia_kgm2 / lead
        return np.array([0.0, 0.0, k * bolt_acc, k * (z_acc - lead * bolt_acc)])

    def actuator_inertia(self, q: np.ndarray) -> np.ndarray:
        """Ground truth: each actuator's apparent inertia at q, the other actuators locked.

        The diagonal of T^T M T, M the multibody's mass matrix over the arm joints and the
        motor-3 rotor, T the map from actuator velocities (z = psi3 + L psi4; the rotor
        turning with the nut travel psi3, as `_rotor_on_nut_travel` makes it). For benches
        and tests; nothing in the graph reads it.
        """
        c, robot = self.client, self.robot
        movable = [i for i in range(pb.getNumJoints(robot, physicsClientId=c))
                   if pb.getJointInfo(robot, i, physicsClientId=c)[2] != pb.JOINT_FIXED]
        saved = [pb.getJointState(robot, i, physicsClientId=c)[0] for i in movable]
        positions = list(saved)
        q = np.asarray(q, dtype=float)
        for index, value in zip(self.arm, q):
            positions[movable.index(index)] = float(value)
        positions[movable.index(self.rotor)] = -q[2] / self.coupling.lead_m_per_rad
        mass = np.array(pb.calculateMassMatrix(robot, positions, physicsClientId=c))
        rows = [movable.index(j) for j in self.arm] + [movable.index(self.rotor)]
        m = mass[np.ix_(rows, rows)]
        t = np.zeros((5, 4))
        t[:4] = self.coupling.joint_from_actuator
        t[4, 2] = -1.0 / self.coupling.lead_m_per_rad
        return np.diag(t.T @ m @ t).copy()

    # --- an operator's hand on the tool ------------------------------------------------
    def hold_by_hand(self) -> None:
        """Hold the TCP where it is with a hand (rigid: position and orientation)."""
        if self.hand is not None:
            return
        c = self.client
        com = pb.getDynamicsInfo(self.robot, self.tcp_link, physicsClientId=c)[3]
        position, orientation = self.link_pose('tcp')
        self.hand = pb.createConstraint(self.robot, self.tcp_link, -1, -1, pb.JOINT_FIXED,
                                        [0.0, 0.0, 0.0], [-v for v in com], position.tolist(),
                                        [0.0, 0.0, 0.0, 1.0], orientation.tolist(),
                                        physicsClientId=c)
        pb.changeConstraint(self.hand, maxForce=HAND_MAX_FORCE_N, physicsClientId=c)

    def move_hand(self, position: np.ndarray, orientation: np.ndarray) -> None:
        """Move the holding hand (world position, xyzw quaternion of the TCP)."""
        if self.hand is None:
            raise WorldError('no hand holds the tool')
        pb.changeConstraint(self.hand, jointChildPivot=list(map(float, position)),
                            jointChildFrameOrientation=list(map(float, orientation)),
                            maxForce=HAND_MAX_FORCE_N, physicsClientId=self.client)

    def release_hand(self) -> None:
        """Let go of the tool."""
        if self.hand is not None:
            pb.removeConstraint(self.hand, physicsClientId=self.client)
            self.hand = None

    def add_step_hook(self, hook) -> None:
        """Call hook() before every physics step (a fixture's load-dependent friction)."""
        self._step_hooks.append(hook)

    def remove_step_hook(self, hook) -> None:
        """Stop calling a hook added by add_step_hook."""
        if hook in self._step_hooks:
            self._step_hooks.remove(hook)

    def consume_external_force(self) -> None:
        """Stop applying the external force set by apply_external_force."""
        self._external = None

    def _apply_rcc(self) -> None:
        c = self.client
        if self.rcc_locked != self._rcc_motors_locked:
            # Joint motor settings persist between steps: switch them only on a change.
            if self.rcc_locked:
                pb.setJointMotorControlArray(self.robot, self.rcc, pb.POSITION_CONTROL,
                                             targetPositions=[0.0] * 4,
                                             forces=[RCC_LOCK_EFFORT] * 4, physicsClientId=c)
            else:
                pb.setJointMotorControlArray(self.robot, self.rcc, pb.VELOCITY_CONTROL,
                                             forces=[0.0] * 4, physicsClientId=c)
            self._rcc_motors_locked = self.rcc_locked
        if self.rcc_locked:
            return
        states = pb.getJointStates(self.robot, self.rcc, physicsClientId=c)
        springs = [-k * s[0] - b * s[1]
                   for k, b, s in zip(self._rcc_stiffness, self._rcc_damping, states)]
        pb.setJointMotorControlArray(self.robot, self.rcc, pb.TORQUE_CONTROL, forces=springs,
                                     physicsClientId=c)

    # --- gripper -----------------------------------------------------------------------
    def _check_engaged(self) -> None:
        if self.breakaway_tripped is not None:
            raise WorldError('the end-effector is disengaged (the break-away device tripped); '
                             'a reset re-attaches it')

    def release_part(self) -> None:
        """Open the gripper: the part becomes a free body where it was."""
        self._check_engaged()
        if not self.grasped:
            raise WorldError('the gripper holds no part')
        c = self.client
        position, orientation = self.link_pose('part')
        state = pb.getLinkState(self.robot, self.part_link, computeLinkVelocity=1,
                                physicsClientId=c)
        collision, visual = part_shapes(self.client, self.part)
        inertial = np.array(self._part_dynamics[3])
        mass = self._part_dynamics[0]
        self.free_part = pb.createMultiBody(
            mass, collision, visual, basePosition=position, baseOrientation=orientation,
            baseInertialFramePosition=inertial.tolist(), physicsClientId=c)
        pb.resetBaseVelocity(self.free_part, state[6], state[7], physicsClientId=c)
        pb.changeVisualShape(self.free_part, -1, rgbaColor=self.part.rgba, physicsClientId=c)
        pb.setCollisionFilterGroupMask(self.free_part, -1, *self.part_collision,
                                       physicsClientId=c)
        self._part_contact(self.free_part, -1)
        # The part's top sits between the fingers: it never collides with the gripper.
        pb.setCollisionFilterPair(self.robot, self.free_part, self.link_index['gripper'], -1, 0,
                                  physicsClientId=c)
        pb.changeDynamics(self.robot, self.part_link, mass=1e-4, physicsClientId=c)
        pb.setCollisionFilterGroupMask(self.robot, self.part_link, 0, 0, physicsClientId=c)
        self.grasped = False

    def free_part_pose(self) -> tuple:
        """Link-frame position and xyzw quaternion of the released part."""
        if self.free_part is None:
            raise WorldError('the part is in the gripper')
        com, orientation = pb.getBasePositionAndOrientation(self.free_part,
                                                            physicsClientId=self.client)
        rotation = np.array(pb.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        return np.array(com) - rotation @ np.array(self._part_dynamics[3]), np.array(orientation)

    def grasp_part(self) -> None:
        """Close the gripper on the free part; it must sit in the gripper's part frame."""
        self._check_engaged()
        if self.grasped:
            raise WorldError('the gripper already holds the part')
        position, orientation = self.link_pose('part')
        free_position, free_orientation = self.free_part_pose()
        distance = float(np.linalg.norm(free_position - position))
        relative = pb.getDifferenceQuaternion(orientation, free_orientation)
        angle = 2.0 * math.acos(min(1.0, abs(relative[3])))
        if distance > REGRASP_DISTANCE_M or angle > REGRASP_ANGLE_RAD:
            raise WorldError(f'no part within reach of the gripper (part {distance * 1e3:.1f}'
                             f' mm, {math.degrees(angle):.1f} deg away)')
        self._grasp_part_link()

    def _grasp_part_link(self) -> None:
        c = self.client
        if self.free_part is not None:
            pb.removeBody(self.free_part, physicsClientId=c)
            self.free_part = None
        pb.changeDynamics(self.robot, self.part_link, mass=self._part_dynamics[0],
                          physicsClientId=c)
        pb.setCollisionFilterGroupMask(self.robot, self.part_link, *self.part_collision,
                                       physicsClientId=c)
        self.grasped = True

    # --- scene -------------------------------------------------------------------------
    def set_part_collision(self, group: int, mask: int, *,
                           lateral_friction: float = None) -> None:
        """Set what the part collides with (Bullet group and mask bits) and its friction.

        lateral_friction: None keeps the part's own.
        """
        self.part_collision = (int(group), int(mask))
        if lateral_friction is not None:
            self._part_friction = float(lateral_friction)
        self._part_contact(self.robot, self.part_link)
        body, link = (self.robot, self.part_link) if self.grasped else (self.free_part, -1)
        pb.setCollisionFilterGroupMask(body, link, *self.part_collision,
                                       physicsClientId=self.client)
        if not self.grasped:
            self._part_contact(body, -1)

    def _part_contact(self, body: int, link: int) -> None:
        """Set the part's friction and contact processing threshold, grasped or released."""
        pb.changeDynamics(body, link, lateralFriction=self._part_friction,
                          contactProcessingThreshold=PART_CONTACT_PROCESSING_M,
                          physicsClientId=self.client)

    def add_box(self, half_extents_m: tuple, position_m: tuple, *, mass_kg: float = 0.0,
                lateral_friction: float = 0.5) -> int:
        """Add a box (static when mass is 0), e.g. a rigid plate to press on."""
        c = self.client
        shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half_extents_m,
                                        physicsClientId=c)
        visual = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half_extents_m,
                                      physicsClientId=c)
        body = pb.createMultiBody(mass_kg, shape, visual, basePosition=position_m,
                                  physicsClientId=c)
        pb.changeDynamics(body, -1, lateralFriction=lateral_friction, physicsClientId=c)
        return body


def _spin_inertia(body: int, joint: int, client: int) -> float:
    """Return a link's inertia about its joint's axis (its inertial frame unrotated)."""
    info = pb.getDynamicsInfo(body, joint, physicsClientId=client)
    if not np.allclose(info[4], (0.0, 0.0, 0.0, 1.0)):
        raise WorldError('the motor-3 rotor needs an unrotated inertial frame')
    axis = np.array(pb.getJointInfo(body, joint, physicsClientId=client)[13])
    return float(axis @ (np.array(info[2]) * axis))


def identification_truth(world: AdeptWorld, q: np.ndarray) -> dict:
    """Return what the identification should find: the plant's values, actuator space.

    Coulomb levels, gravity loads (motor 3's, and its share on motor 4 through the screw),
    apparent inertias at q, the dead bands of motors 1 and 2, motor 3's gain, the amplifiers'
    output offsets, the viscous coefficients. For benches and tests only.
    """
    plant = world.plant
    dead = []
    for curve in plant.motor_curves[:2]:
        zero = [c for c, o in zip(curve.command, curve.output) if o == 0.0]
        dead.append(max(zero))
    curve3 = plant.motor_curves[2]
    gravity = plant.gravity_load_j3_n
    return {'coulomb': plant.friction.coulomb.copy(),
            'gravity': np.array([0.0, 0.0, gravity, world.coupling.lead_m_per_rad * gravity]),
            'inertia': world.actuator_inertia(q),
            'dead_band': np.array(dead),
            'gain3': (curve3.output[1] - curve3.output[0])
            / (curve3.command[1] - curve3.command[0]),
            'windup_j2': plant.windup_j2_nm_per_rad,
            'output_offset': plant.output_offset.copy(),
            'viscous': plant.friction.viscous.copy()}


def part_shapes(client: int, part: Part) -> tuple:
    """(collision shape, visual shape) of a part as a free body, in its part frame."""
    boxes = [isinstance(shape, Box) for shape in part.shapes]
    if len(part.shapes) == 1 and not boxes[0]:
        shape = part.shapes[0]
        collision = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=shape.radius,
                                            height=shape.length,
                                            collisionFramePosition=shape.position,
                                            physicsClientId=client)
        visual = pb.createVisualShape(pb.GEOM_CYLINDER, radius=shape.radius,
                                      length=shape.length, visualFramePosition=shape.position,
                                      rgbaColor=part.rgba, physicsClientId=client)
        return collision, visual
    kinds = [pb.GEOM_BOX if box else pb.GEOM_CYLINDER for box in boxes]
    halves = [list(s.half_extents) if box else [0.0, 0.0, 0.0]
              for s, box in zip(part.shapes, boxes)]
    radii = [0.0 if box else s.radius for s, box in zip(part.shapes, boxes)]
    lengths = [0.0 if box else s.length for s, box in zip(part.shapes, boxes)]
    positions = [list(s.position) for s in part.shapes]
    orientations = [list(pb.getQuaternionFromEuler((0.0, 0.0, s.yaw if box else 0.0)))
                    for s, box in zip(part.shapes, boxes)]
    collision = pb.createCollisionShapeArray(
        shapeTypes=kinds, halfExtents=halves, radii=radii, lengths=lengths,
        collisionFramePositions=positions, collisionFrameOrientations=orientations,
        physicsClientId=client)
    # No rgbaColors here: PyBullet 3.2.7 crashes (segmentation fault) in
    # createVisualShapeArray with colours for 17 or more shapes; release_part colours the body.
    visual = pb.createVisualShapeArray(
        shapeTypes=kinds, halfExtents=halves, radii=radii, lengths=lengths,
        visualFramePositions=positions, visualFrameOrientations=orientations,
        physicsClientId=client)
    return collision, visual
