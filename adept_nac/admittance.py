"""Natural Admittance Control and implicit force control of the AdeptOne (thesis 4.1, 5.4).

Pure numpy on the RobotModel. Task space p = (x, y, z, yaw) of the tip frame; the sensed
environment wrench f_env = (Fx, Fy, Fz, Mz) in base axes is the wrench the environment exerts
on the robot (ft_sensor's /ft_sensor/wrench; Mz is the same at the sensor and the coaxial tip).
"""

from dataclasses import dataclass
import math

import numpy as np

from adept_common.robot import RobotModel
from adept_common.small_vectors import all_true, any_true, clip
from adept_nac.control import (ControlConfigError, finite_vector, IdentifiedParams,
                               one_axis_excess, ServoCheck, spring_damper_radius,
                               STABLE_RADIUS)

MODES = ('nac', 'nac_original', 'ifc')
# Actuator velocity (measured + planned) at which the Coulomb feed-forward reaches its full
# value; below it the feed-forward ramps. Driven by the *model's* velocity, a 1 mm/s ramp on
# J3 flipped +-12 N on micrometre model motion in contact (a 55 Hz limit cycle). On measured
# plus planned velocity it cannot destabilise: it never exceeds the identified Coulomb level,
# which is below the real friction (thesis 3.2), so friction minus feed-forward stays
# dissipative; a narrow ramp on the nut is what rejects the J3/J4 coupling (claim 5).
FRICTION_FF_VELOCITY = np.array([0.05, 0.05, 0.003, 0.5])

# The model's elbow stays this far from the stretched arm (q2 = 0, where the Jacobian is
# singular): an attractor beyond the reach would pull the model through it, and the robot
# after it, flipping the elbow from side to side; near it, the joint velocity of a task-space
# velocity grows as 1 / sin q2 (at q2 = 1e-6, J4's viscous feed-forward was 2548).
ELBOW_MIN_RAD = 0.05
ELBOW_MIN_SIN = math.sin(ELBOW_MIN_RAD)

# Poses over which the gains' integration is checked (integration_radius): the elbow from the
# bound to the joint limit on both sides, the arm turned by quarter steps (the x-y axes turn
# with it; a half turn only flips their signs).
CHECK_SHOULDER_RAD = (0.0, math.pi / 4, math.pi / 2, 3 * math.pi / 4)
CHECK_ELBOWS = 12
AXES = ('x', 'y', 'z', 'yaw')

# Admittance defaults (SI; x, y, z, yaw): z damping ratio 0.8 on the 18 kg of J3, the stiff
# inner servo of eq. (4.4) critically damped on the identified joint inertias.
DEFAULT_ADMITTANCE = {
    'k_vir': [2000.0, 2000.0, 3000.0, 5.0],
    'b_vir': [150.0, 150.0, 372.0, 0.4],
    'nac_kp': [6000.0, 3000.0, 40000.0, 120.0],
    'nac_kv': [390.0, 160.0, 1700.0, 2.0],
    'max_distance': [0.05, 0.05, 0.05, 0.5],
    'max_wrench': [100.0, 100.0, 150.0, 4.0],
    'max_model_speed': [0.0, 0.0, 0.0, 0.0],
}


def square_matrix(value, name: str) -> np.ndarray:
    """Return a 4x4 matrix from 4 values (diagonal) or 16 (row-major)."""
    if len(value) not in (4, 16):
        raise ControlConfigError(f'{name} needs 4 (diagonal) or 16 (4x4) values, '
                                 f'got {len(value)}')
    array = finite_vector(value, len(value), name)
    return np.diag(array) if array.size == 4 else array.reshape(4, 4)


@dataclass(frozen=True)
class AdmittanceGains:
    """Virtual spring/damper (task space) and the stiff inner servo (joint space)."""

    k_vir: np.ndarray
    b_vir: np.ndarray
    kp: np.ndarray
    kv: np.ndarray
    max_distance: np.ndarray
    max_wrench: np.ndarray
    max_model_speed: np.ndarray

    @classmethod
    def create(cls, *, k_vir, b_vir, kp, kv, max_distance, max_wrench,
               max_model_speed=(0.0, 0.0, 0.0, 0.0)) -> 'AdmittanceGains':
        """Validate: K_vir symmetric positive definite, B_vir symmetric positive semidefinite.

        max_model_speed: the NAC model's task-space speed at most this per axis (m/s, rad/s;
        0: no cap). A peg held against a rim while the attractor runs on stores the spring's
        pull; let go, the model runs through it at several times the path's speed into the
        next rim (seed 7014 of the peg-in-maze: 80 mm/s, 454 N).
        """
        k = square_matrix(k_vir, 'k_vir')
        b = square_matrix(b_vir, 'b_vir')
        for name, matrix, strict in (('k_vir', k, True), ('b_vir', b, False)):
            if not np.allclose(matrix, matrix.T):
                raise ControlConfigError(f'{name} must be symmetric')
            smallest = float(np.min(np.linalg.eigvalsh(matrix)))
            if smallest <= 0.0 if strict else smallest < 0.0:
                raise ControlConfigError(f'{name} must be positive '
                                         f"{'definite' if strict else 'semidefinite'}")
        return cls(k_vir=k, b_vir=b,
                   kp=finite_vector(kp, 4, 'kp', strictly_positive=True),
                   kv=finite_vector(kv, 4, 'kv', minimum=0.0),
                   max_distance=finite_vector(max_distance, 4, 'max_distance',
                                              strictly_positive=True),
                   max_wrench=finite_vector(max_wrench, 4, 'max_wrench',
                                            strictly_positive=True),
                   max_model_speed=finite_vector(max_model_speed, 4, 'max_model_speed',
                                                 minimum=0.0))


def damping_for(ratio: np.ndarray, k_vir: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """Diagonal B_vir giving each axis the damping ratio on its apparent inertia."""
    return 2.0 * np.asarray(ratio) * np.sqrt(np.diag(k_vir) * np.diag(inertia))


@dataclass(frozen=True)
class ForceOverride:
    """Per-axis constant force instead of the spring (thesis 5.4: f_z for the presses)."""

    selection: np.ndarray      # bool per axis
    wrench: np.ndarray         # N, N, N, N m

    @classmethod
    def none(cls) -> 'ForceOverride':
        """No axis overridden."""
        return cls(np.zeros(4, bool), np.zeros(4))


@dataclass
class StepInfo:
    """What one cycle did, for /nac/state and /diagnostics."""

    f_vir: np.ndarray
    distance_clamped: bool
    wrench_clamped: bool
    model_limited: bool = False     # the model stopped at a joint limit or the elbow bound


class AdmittanceController:
    """NAC (eq. 4.1-4.5) or IFC (eq. 5.1) with one idealized model of the robot.

    The model has the identified inertia only (no friction, gravity, Coriolis): a diagonal
    H = diag(identified inertia), as identified in thesis 3.3.
    """

    def __init__(self, model: RobotModel, ident: IdentifiedParams, gains: AdmittanceGains,
                 *, dt_s: float, mode: str = 'nac', servo_check: ServoCheck = None) -> None:
        if mode not in MODES:
            raise ControlConfigError(f"mode must be one of {', '.join(MODES)}; got '{mode}'")
        self.model = model
        self.ident = ident
        self.gains = gains
        self.dt_s = float(dt_s)
        self.mode = mode
        self.inertia = np.diag(ident.inertia)
        self.inertia_diagonal = np.asarray(ident.inertia, float)
        self.theta = None
        self.omega = None
        self.joint_lower = model.lower.tolist()       # the model keeps within the robot's
        self.joint_upper = model.upper.tolist()
        self._inverse_inertias = None                 # task-space, over CHECK poses (lazily)
        self._checked = None                          # the last gains found stable
        # The inner servo's check (a ControllerCycle shares its own with its joint PD).
        self.servo_check = servo_check or ServoCheck(model, self.dt_s)
        self.check_gains(gains)

    def task_inverse_inertias(self) -> list:
        """Return the model's task-space inverse inertia J H^-1 J^T per check pose, (q, M^-1)."""
        if self._inverse_inertias is None:
            model, h_inverse = self.model, np.diag(1.0 / self.inertia_diagonal)
            elbow = np.linspace(ELBOW_MIN_RAD, min(-model.lower[1], model.upper[1]),
                                CHECK_ELBOWS)
            poses = [np.array([q1, side * q2, 0.5 * (model.lower[2] + model.upper[2]), 0.0])
                     for q1 in CHECK_SHOULDER_RAD for side in (1.0, -1.0) for q2 in elbow]
            self._inverse_inertias = [(q, model.jacobian(q) @ h_inverse @ model.jacobian(q).T)
                                      for q in poses]
        return self._inverse_inertias

    def integration_radius(self, gains: 'AdmittanceGains') -> tuple:
        """Largest spectral radius of the model's step (eq. 4.3) over the check poses, (r, q).

        Linearised about rest, one cycle maps (p, v) of the model under the virtual spring
        and damper (eq. 4.5, attractor at rest) as spring_damper_radius does, with
        M^-1 = J H^-1 J^T at the pose; above 1, the model's own integration diverges until
        the distance and wrench clamps hold it, and it chatters at max_wrench.
        """
        worst = (0.0, None)
        for q, m_inverse in self.task_inverse_inertias():
            radius = spring_damper_radius(m_inverse, gains.k_vir, gains.b_vir, self.dt_s)
            if radius > worst[0]:
                worst = (radius, q)
        return worst

    def check_gains(self, gains: 'AdmittanceGains') -> None:
        """Refuse gains whose model integration, or inner servo, diverges at dt_s.

        ControlConfigError: the model (k_vir, b_vir: integration_radius), or the inner servo
        of eq. (4.4) on the robot (nac_kp, nac_kv: ServoCheck).
        """
        if gains is self._checked:
            return
        radius, q = self.integration_radius(gains)
        if radius > STABLE_RADIUS:
            m_inverse = np.max([np.diag(mi) for _, mi in self.task_inverse_inertias()], axis=0)
            over = one_axis_excess(AXES, m_inverse, np.diag(gains.k_vir),
                                   np.diag(gains.b_vir), self.dt_s, names=('k_vir', 'b_vir'))
            raise ControlConfigError(
                f'k_vir and b_vir make the NAC model diverge at {self.dt_s * 1e3:g} ms cycles '
                f'(spectral radius {radius:.3g} with the elbow at {q[1]:.2f} rad)'
                + (f": too high on {', '.join(over)}" if over else
                   ': lower them (their off-diagonal terms couple the axes)'))
        self.servo_check.check(gains.kp, gains.kv, names=('nac_kp', 'nac_kv'))
        self._checked = gains

    def reset(self, q: np.ndarray) -> None:
        """Put the model at rest on the robot (bumpless start or mode switch)."""
        self.theta = np.array(q, dtype=float)
        self.omega = np.zeros(4)

    def set_mode(self, mode: str, q: np.ndarray) -> None:
        """Switch law; the model is re-initialised to the robot's state."""
        if mode not in MODES:
            raise ControlConfigError(f"mode must be one of {', '.join(MODES)}; got '{mode}'")
        self.mode = mode
        self.reset(q)

    def _virtual_wrench(self, p_attr, v_attr, p, v, override) -> tuple:
        g = self.gains
        error = np.asarray(p_attr, float) - p
        distance_clamped = any_true(np.abs(error) > g.max_distance)
        error = clip(error, -g.max_distance, g.max_distance)
        spring = g.k_vir @ error
        spring = np.where(override.selection, override.wrench, spring)
        f_vir = spring + g.b_vir @ (np.asarray(v_attr, float) - v)
        wrench_clamped = any_true(np.abs(f_vir) > g.max_wrench)
        return clip(f_vir, -g.max_wrench, g.max_wrench), distance_clamped, wrench_clamped

    def update(self, q: np.ndarray, qd: np.ndarray, p_attr: np.ndarray, v_attr: np.ndarray,
               f_env: np.ndarray, override: ForceOverride) -> tuple:
        """One control cycle: (joint efforts, actuator friction feed-forward, StepInfo)."""
        if self.theta is None:
            self.reset(q)
        model = self.model
        jacobian = model.jacobian(q)
        if self.mode != 'nac':           # the robot's own pose: only eq. (4.1) and (5.1)
            p = model.forward_kinematics(q)
            v = jacobian @ qd
        if self.mode == 'ifc':
            # eq. (5.1): spring to the attractor, damping on the actual velocity.
            f_vir, dc, wc = self._virtual_wrench(p_attr, np.zeros(4), p, v, override)
            self.reset(q)                       # no model: keep it on the robot
            return jacobian.T @ f_vir, None, StepInfo(f_vir, dc, wc)
        jacobian_m = model.jacobian(self.theta)
        if self.mode == 'nac':
            # eq. (4.5): the spring pulls the model toward the attractor.
            p_ref = model.forward_kinematics(self.theta)
            v_ref = jacobian_m @ self.omega
        else:
            # eq. (4.1): the spring acts between attractor and the physical robot.
            p_ref, v_ref = p, v
        f_vir, dc, wc = self._virtual_wrench(p_attr, v_attr, p_ref, v_ref, override)
        tau_model = jacobian_m.T @ (f_vir + np.asarray(f_env, float))        # eq. (4.2)
        alpha = tau_model / self.inertia_diagonal        # eq. (4.3), H diagonal
        self.omega = self._capped(jacobian_m, self.omega + alpha * self.dt_s)
        limited = self._advance_model()
        tau = (self.gains.kp * (self.theta - q) + self.gains.kv * (self.omega - qd)
               + jacobian.T @ f_vir)                                          # eq. (4.4)
        # Sign of the friction to compensate: the measured motion plus the planned one (the
        # attractor's velocity in joint space), which announces reversals ahead of the robot.
        v_attr = np.asarray(v_attr, float)
        moving = any_true(v_attr) and abs(math.sin(q[1])) >= ELBOW_MIN_SIN
        planned = np.linalg.solve(jacobian, v_attr) if moving else 0.0
        psi_dot = model.coupling.actuator_positions(qd + planned)
        friction_ff = self.ident.coulomb_friction \
            * clip(psi_dot / FRICTION_FF_VELOCITY, -1.0, 1.0)
        if moving:
            # Viscous friction along the planned motion only (J4's, thesis 3.3): fed back on
            # the measured velocity it would be negative damping.
            friction_ff = friction_ff + self.ident.viscous_friction \
                * model.coupling.actuator_positions(planned)
        return tau, friction_ff, StepInfo(f_vir, dc, wc, limited)

    def _advance_model(self) -> bool:
        """Integrate the model's joints (eq. 4.3) within the robot's reach; True if stopped.

        A joint that would pass its limit, or the elbow that would come closer than
        ELBOW_MIN_RAD to the stretched arm on its side, stops there with its speed zeroed.
        A model already beyond a bound (reset on a robot there) is not pushed back: it only
        cannot go further.
        """
        theta = self.theta + self.omega * self.dt_s
        values = theta.tolist()
        lo, hi = self.joint_lower, self.joint_upper
        q1, q2, q3, q4 = values
        if lo[0] <= q1 <= hi[0] and lo[1] <= q2 <= hi[1] and lo[2] <= q3 <= hi[2] \
                and lo[3] <= q4 <= hi[3] and abs(q2) >= ELBOW_MIN_RAD \
                and (q2 >= 0.0) == (self.theta.item(1) >= 0.0):
            self.theta = theta                                 # within every bound
            return False
        before = self.theta.tolist()
        lower = [min(limit, was) for limit, was in zip(lo, before)]
        upper = [max(limit, was) for limit, was in zip(hi, before)]
        side = 1.0 if before[1] >= 0.0 else -1.0
        elbow = min(ELBOW_MIN_RAD, side * before[1])          # |q2| may not fall below this
        if side > 0.0:
            lower[1] = max(lower[1], elbow)
        else:
            upper[1] = min(upper[1], -elbow)
        limited = False
        for i, value in enumerate(values):
            if value < lower[i] or value > upper[i]:
                values[i] = lower[i] if value < lower[i] else upper[i]
                self.omega[i] = 0.0
                limited = True
        self.theta = np.array(values) if limited else theta
        return limited

    def _capped(self, jacobian: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Return the model's joint speeds with its task speed within max_model_speed."""
        cap = self.gains.max_model_speed
        if not any_true(cap):
            return omega
        limit = np.where(cap > 0.0, cap, np.inf)
        speed = jacobian @ omega
        if all_true(np.abs(speed) <= limit):
            return omega
        if abs(math.sin(self.theta[1])) < ELBOW_MIN_SIN:     # near singular: scale, no solve
            return omega * float(np.min(limit / np.maximum(np.abs(speed), 1e-300)))
        return np.linalg.solve(jacobian, clip(speed, -limit, limit))

    def cartesian_inertia(self, q: np.ndarray) -> np.ndarray:
        """Apparent task-space inertia of the model, (J H^-1 J^T)^-1."""
        jacobian = self.model.jacobian(q)
        return np.linalg.inv(jacobian @ np.linalg.solve(self.inertia, jacobian.T))


def default_gains(**overrides) -> AdmittanceGains:
    """Return the nac_controller's default gains (DEFAULT_ADMITTANCE), some replaced."""
    values = dict(DEFAULT_ADMITTANCE, **overrides)
    return AdmittanceGains.create(k_vir=values['k_vir'], b_vir=values['b_vir'],
                                  kp=values['nac_kp'], kv=values['nac_kv'],
                                  max_distance=values['max_distance'],
                                  max_wrench=values['max_wrench'],
                                  max_model_speed=values['max_model_speed'])
