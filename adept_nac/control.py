"""Joint-level control of the AdeptOne: identified parameters, motor corrections, joint PD.

Pure numpy. The NAC and IFC laws build on the same pieces (actuator mapping, corrections).
"""

from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np
import yaml

from adept_common.robot import JOINT_NAMES, NutAndBolt, RobotModel
from adept_common.small_vectors import clip


# Joint PD defaults: critically damped on the identified inertias (6.5, 2.1, 18, 0.008);
# integral clamped near the Coulomb levels (8, 4.5, 12, 0.37) so it only removes stiction
# offsets. The one source for nac_controller's parameters, the rigs and the benches.
DEFAULT_PD = {
    'kp': [6000.0, 3000.0, 40000.0, 60.0],
    'kd': [390.0, 160.0, 1700.0, 1.4],
    'ki': [20000.0, 10000.0, 200000.0, 200.0],
    'integral_limit': [12.0, 7.0, 20.0, 0.6],
    'max_joint_velocity': [1.0, 1.0, 0.2, 3.0],
}


# Elbow angles over which a joint servo's gains are checked (ServoCheck): the robot's inertia
# depends on the elbow only.
SERVO_CHECK_ELBOWS = 12
# A loop whose step has a spectral radius up to this is accepted: 1 is an undamped spring
# (kd 0), which rounding puts a little either side of 1.
STABLE_RADIUS = 1.0 + 1e-6
CHECKED_KEPT = 64           # gains found stable that a ServoCheck remembers


class ControlConfigError(ValueError):
    """Gains or identified parameters are malformed or not physically meaningful."""


def spring_damper_radius(m_inverse: np.ndarray, stiffness: np.ndarray, damping: np.ndarray,
                         dt_s: float) -> float:
    """Spectral radius of one cycle of M x'' = -K x - B x' as a 1 kHz loop integrates it.

    Linearised about rest, one cycle of dt maps (x, v) to v' = v - dt M^-1 (K x + B v),
    x' = x + dt v': semi-implicit Euler, which is both the NAC model's integration (eq. 4.3)
    and Bullet's step of the robot under a servo computed from the state before the step.
    Above 1 the loop diverges; for one axis of inertia m it is below 1 iff b dt / m < 2 and
    (k dt^2 + 2 b dt) / m < 4 (one_axis_excess).
    """
    eye = np.eye(len(m_inverse))
    spring = dt_s * m_inverse @ stiffness
    damped = eye - dt_s * m_inverse @ damping
    step = np.block([[eye - dt_s * spring, dt_s * damped], [-spring, damped]])
    return float(np.max(np.abs(np.linalg.eigvals(step))))


def one_axis_excess(labels, m_inverse_diagonal, stiffness, damping, dt_s: float, *,
                    names: tuple) -> list:
    """Describe the axes whose gains pass the one-axis bound of spring_damper_radius.

    names: the stiffness and the damping parameters' names. Coupled axes can diverge with
    every axis within its own bound: then the list is empty.
    """
    k_name, b_name = names
    over = []
    for label, mi, k, b in zip(labels, np.asarray(m_inverse_diagonal, float).tolist(),
                               np.asarray(stiffness, float).tolist(),
                               np.asarray(damping, float).tolist()):
        b_max = 2.0 / (dt_s * mi)                          # b dt / m < 2
        k_max = 4.0 / (dt_s * dt_s * mi) - 2.0 * b / dt_s  # (k dt^2 + 2 b dt) / m < 4
        if b >= b_max:
            over.append(f'{label} ({b_name} {b:g} above {b_max:.3g})')
        elif k >= k_max:
            over.append(f'{label} ({k_name} {k:g} above {k_max:.3g} with {b_name} {b:g})')
    return over


class ServoCheck:
    """Refuse joint servo gains whose loop on the robot diverges at the control period.

    The joint PD (mode pd, and raw on the actuators) and NAC's inner servo (eq. 4.4) command
    kp (q_ref - q) + kd (v_ref - v) from the state before each 1 ms step. Their loop is
    checked on the robot model's joint-space inertia M(q) (the rotors' reflected inertia
    included; the identified inertias are its values at the 90 deg elbow) with the elbow from
    stretched to its limit, coupling between the joints included (spring_damper_radius),
    and on the actuators' (the nut and bolt couple motor 3 to J4: raw mode's PD).
    Friction, the motors' curves and the clamped integral term are left out: friction hides
    a diverging servo at small amplitude (J2's kd at 0.8 of its decoupled bound held still
    from rest), not against a disturbance.
    """

    def __init__(self, model: RobotModel, dt_s: float) -> None:
        self.dt_s = float(dt_s)
        q3 = 0.5 * (model.lower[2] + model.upper[2])
        # psi = T q: on the actuators (raw) the arm's inverse inertia is T M^-1 T^T.
        to_actuators = np.array([model.coupling.actuator_positions(unit)
                                 for unit in np.eye(4)]).T
        self.poses = []
        for q2 in np.linspace(0.0, model.upper[1], SERVO_CHECK_ELBOWS).tolist():
            m_inverse = np.linalg.inv(model.inertia(np.array([0.0, q2, q3, 0.0])))
            self.poses += [(q2, m_inverse), (q2, to_actuators @ m_inverse @ to_actuators.T)]
        self._checked = set()                  # (kp, kd) found stable, a few

    def radius(self, kp, kd) -> tuple:
        """Largest spectral radius of the servo's loop over the elbow's range, (r, q2)."""
        stiffness, damping = np.diag(np.asarray(kp, float)), np.diag(np.asarray(kd, float))
        return max((spring_damper_radius(m_inverse, stiffness, damping, self.dt_s), q2)
                   for q2, m_inverse in self.poses)

    def check(self, kp, kd, *, names: tuple = ('kp', 'kd')) -> None:
        """Raise ControlConfigError naming the joints if this servo diverges."""
        key = (np.asarray(kp, float).tobytes(), np.asarray(kd, float).tobytes())
        if key in self._checked:
            return
        radius, q2 = self.radius(kp, kd)
        if radius > STABLE_RADIUS:
            worst = np.max([np.diag(m_inverse) for _, m_inverse in self.poses], axis=0)
            over = one_axis_excess(JOINT_NAMES, worst, kp, kd, self.dt_s, names=names)
            raise ControlConfigError(
                f'{names[0]} and {names[1]} make the joint servo diverge at '
                f'{self.dt_s * 1e3:g} ms cycles (spectral radius {radius:.3g} with the elbow '
                f'at {q2:.2f} rad)' + (f": too high on {', '.join(over)}" if over else
                                       ': lower them (the joints are coupled)'))
        if len(self._checked) >= CHECKED_KEPT:
            self._checked.clear()
        self._checked.add(key)


def finite_vector(value, size: int, name: str, *, minimum: float = None,
                  strictly_positive: bool = False) -> np.ndarray:
    """Validate a parameter array: right size, finite, and optionally bounded below."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ControlConfigError(f'{name} must be numbers') from error
    if array.shape != (size,):
        raise ControlConfigError(f'{name} needs {size} values, got {array.size}')
    if not np.all(np.isfinite(array)):
        raise ControlConfigError(f'{name} must be finite')
    if strictly_positive and np.any(array <= 0.0):
        raise ControlConfigError(f'{name} must be positive')
    if minimum is not None and np.any(array < minimum):
        raise ControlConfigError(f'{name} must be >= {minimum}')
    return array


@dataclass(frozen=True)
class IdentifiedParams:
    """The controller's knowledge of the robot (config/identified.yaml), actuator space."""

    coulomb_friction: np.ndarray
    gravity_load: np.ndarray
    inertia: np.ndarray
    dead_band: np.ndarray
    motor3_scale: float
    motor4_offset: float
    motor4_threshold: float
    command_limit: np.ndarray
    motor3_offset: float = 0.0
    viscous_friction: np.ndarray = field(default_factory=lambda: np.zeros(4))  # planned only

    @classmethod
    def from_dict(cls, data: dict) -> 'IdentifiedParams':
        """Validate the YAML structure."""
        try:
            params = cls(
                coulomb_friction=finite_vector(data['coulomb_friction'], 4, 'coulomb_friction',
                                               minimum=0.0),
                gravity_load=finite_vector(data['gravity_load'], 4, 'gravity_load'),
                inertia=finite_vector(data['inertia'], 4, 'inertia', strictly_positive=True),
                dead_band=finite_vector(data['dead_band'], 4, 'dead_band', minimum=0.0),
                motor3_scale=float(data['motor3_scale']),
                motor4_offset=float(data['motor4_offset']),
                motor4_threshold=float(data['motor4_threshold']),
                command_limit=finite_vector(data['command_limit'], 4, 'command_limit',
                                            strictly_positive=True),
                motor3_offset=float(data.get('motor3_offset', 0.0)),
                viscous_friction=finite_vector(data.get('viscous_friction', [0.0] * 4), 4,
                                               'viscous_friction', minimum=0.0))
        except KeyError as error:
            raise ControlConfigError(f'identified parameters miss {error}') from error
        if not params.motor3_scale > 0.0:
            raise ControlConfigError('motor3_scale must be positive')
        if not math.isfinite(params.motor3_offset):
            raise ControlConfigError('motor3_offset must be finite')
        if not 0.0 <= params.motor4_offset <= params.motor4_threshold:
            raise ControlConfigError('need 0 <= motor4_offset <= motor4_threshold')
        return params

    @classmethod
    def load(cls, path: Path) -> 'IdentifiedParams':
        """Load config/identified.yaml."""
        data = yaml.safe_load(Path(path).read_text())
        if not isinstance(data, dict):
            raise ControlConfigError(f'{path}: expected a mapping')
        return cls.from_dict(data)


def motor_correction(desired: np.ndarray, ident: IdentifiedParams) -> np.ndarray:
    """Commands that make the motors output the desired actuator efforts (thesis 3.1.3).

    Eq. (3.1.7), (3.1.8): dead-band compensation on motors 1 and 2; motor 3 commanded at
    0.75 of the desired force (less its amplifier's output offset, when one is identified);
    motor 4: desired - 0.3 N m above 0.6 N m, half of it below.
    """
    desired = np.asarray(desired, dtype=float)
    command = desired + ident.dead_band * np.sign(desired)
    command[2] = ident.motor3_scale * (desired[2] - ident.motor3_offset)
    tau4 = desired[3]
    if abs(tau4) >= ident.motor4_threshold:
        command[3] = tau4 - math.copysign(ident.motor4_offset, tau4)
    else:
        command[3] = tau4 * (ident.motor4_threshold - ident.motor4_offset) \
            / ident.motor4_threshold
    return clip(command, -ident.command_limit, ident.command_limit)


def corrected_output(command: np.ndarray, ident: IdentifiedParams) -> np.ndarray:
    """Actuator efforts the motors give for raw commands, as the corrections model them.

    The inverse of motor_correction (thesis 3.1.3) inside the command limits: what an
    identification experiment reads from the commands it sent in raw mode.
    """
    command = np.asarray(command, dtype=float)
    dead = np.asarray(ident.dead_band, dtype=float)
    output = np.sign(command) * np.maximum(np.abs(command) - dead, 0.0)
    output[2] = command[2] / ident.motor3_scale + ident.motor3_offset
    c4, threshold, offset = command[3], ident.motor4_threshold, ident.motor4_offset
    if abs(c4) >= threshold - offset:
        output[3] = c4 + math.copysign(offset, c4)
    else:
        output[3] = c4 * threshold / (threshold - offset) if threshold > offset else c4
    return output


@dataclass(frozen=True)
class RawSettings:
    """The raw mode's experiment settings (robot identification, thesis ch. 3).

    Actuator-space PD on the servoed actuators (the others get no PD effort), plus a constant
    effort per actuator, plus a Coulomb feed-forward along the reference velocity's sign, plus
    a sine of sine_amplitude (rad or m per actuator) at sine_frequency_hz added to the
    reference. No gravity, friction or motor correction: the command is what is sent.
    """

    servo: tuple = (True, True, True, True)
    effort: tuple = (0.0, 0.0, 0.0, 0.0)
    coulomb_ff: tuple = (0.0, 0.0, 0.0, 0.0)
    sine_amplitude: tuple = (0.0, 0.0, 0.0, 0.0)
    sine_frequency_hz: float = 0.0

    @classmethod
    def create(cls, *, servo=(True,) * 4, effort=(0.0,) * 4, coulomb_ff=(0.0,) * 4,
               sine_amplitude=(0.0,) * 4, sine_frequency_hz: float = 0.0) -> 'RawSettings':
        """Validate: four flags, four finite efforts, amplitudes >= 0, 0 <= f <= 50 Hz."""
        servo = tuple(bool(v) for v in servo)
        if len(servo) != 4:
            raise ControlConfigError(f'raw_servo needs 4 values, got {len(servo)}')
        frequency = float(sine_frequency_hz)
        if not (math.isfinite(frequency) and 0.0 <= frequency <= 50.0):
            raise ControlConfigError(f'raw_sine_frequency_hz must be in [0, 50], got '
                                     f'{sine_frequency_hz}')
        return cls(servo=servo,
                   effort=tuple(finite_vector(effort, 4, 'raw_effort')),
                   coulomb_ff=tuple(finite_vector(coulomb_ff, 4, 'raw_coulomb_ff',
                                                  minimum=0.0)),
                   sine_amplitude=tuple(finite_vector(sine_amplitude, 4, 'raw_sine_amplitude',
                                                      minimum=0.0)),
                   sine_frequency_hz=frequency)


def actuator_command(tau_joint: np.ndarray, coupling: NutAndBolt,
                     ident: IdentifiedParams, *, friction_ff: np.ndarray = None) -> np.ndarray:
    """Motor commands for desired joint efforts: coupling, gravity, friction, corrections."""
    desired = coupling.actuator_efforts(tau_joint) + ident.gravity_load
    if friction_ff is not None:
        desired = desired + friction_ff
    return motor_correction(desired, ident)


@dataclass(frozen=True)
class PdGains:
    """Joint PD(+I) gains and reference limits; immutable, swapped in between cycles."""

    kp: np.ndarray
    kd: np.ndarray
    ki: np.ndarray
    integral_limit: np.ndarray
    max_velocity: np.ndarray

    @classmethod
    def create(cls, *, kp, kd, ki, integral_limit, max_velocity) -> 'PdGains':
        """Validate: non-negative gains, positive stiffness and velocity limits."""
        return cls(kp=finite_vector(kp, 4, 'kp', strictly_positive=True),
                   kd=finite_vector(kd, 4, 'kd', minimum=0.0),
                   ki=finite_vector(ki, 4, 'ki', minimum=0.0),
                   integral_limit=finite_vector(integral_limit, 4, 'integral_limit',
                                                minimum=0.0),
                   max_velocity=finite_vector(max_velocity, 4, 'max_velocity',
                                              strictly_positive=True))


@dataclass
class JointPd:
    """Joint PD with gravity feed-forward toward a rate-limited reference.

    The reference moves toward the target at most max_velocity per joint, so a far target is
    approached along a straight joint-space line; an integral term (clamped) removes the
    stiction offset at rest.
    """

    gains: PdGains
    dt_s: float
    reference: np.ndarray = None
    target: np.ndarray = None
    integral: np.ndarray = field(default_factory=lambda: np.zeros(4))

    def reset(self, q: np.ndarray) -> None:
        """Hold the current position (bumpless start)."""
        self.reference = np.array(q, dtype=float)
        self.target = np.array(q, dtype=float)
        self.integral = np.zeros(4)

    def set_target(self, q_target: np.ndarray) -> None:
        """Set a new joint target; the reference ramps toward it."""
        self.target = np.array(q_target, dtype=float)

    def update(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """One control cycle: advance the reference and return the joint efforts."""
        if self.reference is None:
            self.reset(q)
        step = clip(self.target - self.reference, -self.gains.max_velocity * self.dt_s,
                    self.gains.max_velocity * self.dt_s)
        self.reference = self.reference + step
        velocity_ref = step / self.dt_s
        error = self.reference - q
        limit = self.gains.integral_limit
        self.integral = clip(self.integral + self.gains.ki * error * self.dt_s, -limit, limit)
        return self.gains.kp * error + self.gains.kd * (velocity_ref - qd) + self.integral

    @property
    def settled(self) -> bool:
        """Whether the reference has reached the target."""
        return self.reference is not None and bool(np.all(self.reference == self.target))


def default_pd_gains(**overrides) -> PdGains:
    """Return nac_controller's default PD gains (DEFAULT_PD), some replaced."""
    values = dict(DEFAULT_PD, **overrides)
    return PdGains.create(kp=values['kp'], kd=values['kd'], ki=values['ki'],
                          integral_limit=values['integral_limit'],
                          max_velocity=values['max_joint_velocity'])
