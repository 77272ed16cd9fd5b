"""Joint-level control of the AdeptOne: identified parameters, motor corrections, joint PD.

Pure numpy. The NAC and IFC laws build on the same pieces (actuator mapping, corrections).
"""

from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np
import yaml

from adept_common.robot import NutAndBolt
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


class ControlConfigError(ValueError):
    """Gains or identified parameters are malformed or not physically meaningful."""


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
