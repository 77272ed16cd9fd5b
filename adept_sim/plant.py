"""Actuator non-idealities of the simulated AdeptOne (the ground truth of config/plant.yaml).

Everything here is in actuator space (motor1, motor2, motor3 nut travel in N, motor4), with
the thesis' identified values (ch. 3). Pure numpy: the PyBullet world applies it.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np
import yaml

N_ACTUATORS = 4


class PlantConfigError(ValueError):
    """config/plant.yaml is malformed or physically meaningless."""


@dataclass(frozen=True)
class MotorCurve:
    """Odd, piecewise-linear motor output characteristic: output = f(command) (thesis 3.1)."""

    command: tuple
    output: tuple

    def __post_init__(self) -> None:
        cmd = np.asarray(self.command, dtype=float)
        out = np.asarray(self.output, dtype=float)
        if cmd.ndim != 1 or cmd.size < 2 or cmd.size != out.size:
            raise PlantConfigError('a motor curve needs at least two (command, output) points')
        if cmd[0] != 0.0 or out[0] != 0.0:
            raise PlantConfigError('a motor curve starts at (0, 0)')
        if np.any(np.diff(cmd) <= 0.0) or np.any(np.diff(out) < 0.0):
            raise PlantConfigError('a motor curve must be increasing in command and output')
        if not (np.all(np.isfinite(cmd)) and np.all(np.isfinite(out))):
            raise PlantConfigError('a motor curve must be finite')

    def __call__(self, command: float) -> float:
        """Output effort for a commanded effort."""
        magnitude = abs(command)
        cmd = self.command
        out = self.output
        # Plain Python over a handful of points: np.interp costs more per call (hot path).
        for i in range(1, len(cmd)):
            if magnitude <= cmd[i] or i == len(cmd) - 1:
                slope = (out[i] - out[i - 1]) / (cmd[i] - cmd[i - 1])
                value = out[i - 1] + slope * (magnitude - cmd[i - 1])
                break
        return math.copysign(value, command) if command != 0.0 else 0.0


@dataclass(frozen=True)
class Friction:
    """Per-actuator friction: Coulomb with a Stribeck rise at low speed, plus viscous."""

    coulomb: np.ndarray
    static: np.ndarray
    stribeck_velocity: np.ndarray
    viscous: np.ndarray

    def limit(self, velocity: np.ndarray) -> np.ndarray:
        """Magnitude of the friction effort at the actuator velocities (stiction at rest)."""
        speed = np.abs(np.asarray(velocity, dtype=float))
        stribeck = (self.static - self.coulomb) * np.exp(-(speed / self.stribeck_velocity) ** 2)
        return self.coulomb + stribeck + self.viscous * speed

    def effort(self, velocity: np.ndarray) -> np.ndarray:
        """Friction effort on the moving actuators (opposes the velocity)."""
        velocity = np.asarray(velocity, dtype=float)
        return -np.sign(velocity) * self.limit(velocity)


@dataclass(frozen=True)
class RccParams:
    """The remote centre compliance below the sensor (thesis ch. 2)."""

    lateral_stiffness_n_per_m: float
    lateral_damping_n_s_per_m: float
    tilt_stiffness_nm_per_rad: float
    tilt_damping_nm_s_per_rad: float
    locked_at_start: bool


@dataclass(frozen=True)
class BreakawayParams:
    """The break-away device above the sensor (thesis ch. 2): its trip loads and tether.

    It disengages when the tangential force through it or the bending moment about it passes
    its threshold (0 disables that criterion) for at least duration_s (0: a single step).
    """

    tangential_force_n: float = 0.0
    bending_moment_nm: float = 0.0
    duration_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ('tangential_force_n', 'bending_moment_nm', 'duration_s'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise PlantConfigError(f'breakaway.{name} must be a number >= 0, got {value!r}')


@dataclass(frozen=True)
class SensorParams:
    """Raw gauge model of the JR3: raw = crosstalk @ wrench_sensor + bias."""

    crosstalk: np.ndarray
    bias: np.ndarray


@dataclass(frozen=True)
class PlantParams:
    """Everything the simulator knows about the robot that the controller must not."""

    friction: Friction
    gravity_load_j3_n: float
    motor_curves: tuple
    command_limit: np.ndarray
    rcc: RccParams
    sensor: SensorParams
    breakaway: BreakawayParams = BreakawayParams()
    windup_j2_nm_per_rad: float = 0.0
    output_offset: np.ndarray = field(default_factory=lambda: np.zeros(N_ACTUATORS))

    def windup_j2_nm(self, q2_rad: float) -> float:
        """Return the J2 belt's wind-up torque at q2 (thesis 3.2: not friction; 0 mid-range)."""
        return -self.windup_j2_nm_per_rad * q2_rad

    def motor_output(self, command: np.ndarray) -> np.ndarray:
        """Return the powered actuators' efforts for commands: saturation, curve, offset.

        The amplifiers' output offset is there whenever they are powered, commanded 0 or not
        (power off: no output at all, the world's business).
        """
        # Scalars, not np.clip on a 4-vector (hot path: every physics step); the same
        # numbers: clipping and one addition per actuator.
        return np.array([curve(min(max(c, -limit), limit)) + offset for curve, c, limit, offset
                         in zip(self.motor_curves, np.asarray(command, dtype=float).tolist(),
                                self.command_limit.tolist(), self.output_offset.tolist())])


def _vector(data: dict, key: str, size: int, *, positive: bool = False) -> np.ndarray:
    if key not in data:
        raise PlantConfigError(f"missing '{key}'")
    try:
        value = np.asarray(data[key], dtype=float)
    except (TypeError, ValueError) as error:
        raise PlantConfigError(f"'{key}' must be numbers") from error
    if value.shape != (size,):
        raise PlantConfigError(f"'{key}' needs {size} values, got {value.size}")
    if not np.all(np.isfinite(value)):
        raise PlantConfigError(f"'{key}' must be finite")
    if positive and np.any(value <= 0.0):
        raise PlantConfigError(f"'{key}' must be positive")
    if np.any(value < 0.0) and key not in ('bias', 'crosstalk', 'output_offset'):
        raise PlantConfigError(f"'{key}' must not be negative")
    return value


def plant_from_dict(data: dict) -> PlantParams:
    """Validate and build the plant parameters from the YAML structure."""
    try:
        fr = data['friction']
        friction = Friction(
            coulomb=_vector(fr, 'coulomb', N_ACTUATORS),
            static=_vector(fr, 'static', N_ACTUATORS),
            stribeck_velocity=_vector(fr, 'stribeck_velocity', N_ACTUATORS, positive=True),
            viscous=_vector(fr, 'viscous', N_ACTUATORS))
        if np.any(friction.static < friction.coulomb):
            raise PlantConfigError('static friction must be at least the Coulomb level')
        curves = tuple(MotorCurve(tuple(data['motor_output'][f'motor{i + 1}']['command']),
                                  tuple(data['motor_output'][f'motor{i + 1}']['output']))
                       for i in range(N_ACTUATORS))
        rcc = data['rcc']
        rcc_params = RccParams(**{k: (bool(v) if k == 'locked_at_start' else float(v))
                                  for k, v in rcc.items()})
        breakaway = data.get('breakaway', {})
        known = {'tangential_force_n', 'bending_moment_nm', 'duration_s'}
        if not isinstance(breakaway, dict) or set(breakaway) - known:
            raise PlantConfigError("'breakaway' takes tangential_force_n, bending_moment_nm "
                                   'and duration_s')
        breakaway = BreakawayParams(**{k: float(v) for k, v in breakaway.items()})
        sensor = data['sensor']
        crosstalk = _vector(sensor, 'crosstalk', 36).reshape(6, 6)
        if abs(np.linalg.det(crosstalk)) < 1e-6:
            raise PlantConfigError('sensor crosstalk matrix is singular')
        gravity = float(data['gravity_load_j3_n'])
        if not math.isfinite(gravity):
            raise PlantConfigError('gravity_load_j3_n must be finite')
        windup = float(data.get('windup_j2_nm_per_rad', 0.0))
        if not (math.isfinite(windup) and windup >= 0.0):
            raise PlantConfigError(f'windup_j2_nm_per_rad must be a number >= 0, got {windup}')
        offset = (_vector(data, 'output_offset', N_ACTUATORS) if 'output_offset' in data
                  else np.zeros(N_ACTUATORS))
        return PlantParams(friction=friction, gravity_load_j3_n=gravity, motor_curves=curves,
                           command_limit=_vector(data, 'command_limit', N_ACTUATORS,
                                                 positive=True),
                           rcc=rcc_params,
                           sensor=SensorParams(crosstalk, _vector(sensor, 'bias', 6)),
                           breakaway=breakaway, windup_j2_nm_per_rad=windup,
                           output_offset=offset)
    except KeyError as error:
        raise PlantConfigError(f'missing key {error}') from error
    except TypeError as error:
        raise PlantConfigError(f'malformed plant description: {error}') from error


def load_plant(path: Path) -> PlantParams:
    """Load config/plant.yaml."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as error:
        raise PlantConfigError(f'{path}: {error}') from error
    if not isinstance(data, dict):
        raise PlantConfigError(f'{path}: expected a mapping')
    return plant_from_dict(data)
