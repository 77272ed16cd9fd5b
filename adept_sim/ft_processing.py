"""The JR3 board's processing chain, pure numpy (thesis ch. 2).

raw gauges -> noise -> decoupling matrix -> saturation of the horizontal forces -> bias
(tare) -> low-pass filter -> rotation into the base frame. Moments stay about the sensor's
origin; in the base frame only the axes turn (the SCARA keeps the sensor level).
"""

from collections import deque
from dataclasses import dataclass
import math

import numpy as np

from adept_common.seeding import seeded_rng
from adept_common.small_vectors import any_true, clip

# The sensor noise's stream of the trial seed (adept_common.seeding).
NOISE_STREAM = 'ft_sensor/noise'


# A decoupling matrix is an invertible calibration: a condition number above this loses or
# amplifies whole channels. Noise beyond these is no sensor (the JR3 reads 85 N, 8 N m).
MAX_DECOUPLING_CONDITION = 1e6
MAX_NOISE_STD = np.array([10.0, 10.0, 10.0, 1.0, 1.0, 1.0])


class FtConfigError(ValueError):
    """Sensor processing parameters are invalid."""


@dataclass(frozen=True)
class FtConfig:
    """Parameters of the processing chain (validated on construction)."""

    decoupling: np.ndarray
    noise_std: np.ndarray
    cutoff_hz: float
    dt_s: float
    saturation_force_n: float
    tare_samples: int

    def __post_init__(self) -> None:
        if np.asarray(self.decoupling).shape != (6, 6):
            raise FtConfigError('decoupling matrix needs 36 values (6x6, row-major)')
        if not np.all(np.isfinite(self.decoupling)):
            raise FtConfigError('decoupling matrix must be finite')
        condition = np.linalg.cond(self.decoupling)
        if not condition < MAX_DECOUPLING_CONDITION:
            raise FtConfigError(f'decoupling matrix is singular or nearly so (condition number '
                                f'{condition:.3g}, at most {MAX_DECOUPLING_CONDITION:g}): it '
                                'would lose or amplify whole channels')
        noise = np.asarray(self.noise_std, float)
        if noise.shape != (6,) or not np.all(np.isfinite(noise)) or np.any(noise < 0):
            raise FtConfigError('noise_std needs 6 finite, non-negative values')
        if np.any(noise > MAX_NOISE_STD):
            raise FtConfigError(f'noise_std above the sensor range: at most '
                                f'{MAX_NOISE_STD[0]:g} N and {MAX_NOISE_STD[3]:g} N m')
        if not 0.0 < self.cutoff_hz < 0.5 / self.dt_s:
            raise FtConfigError(f'cutoff_hz must lie in (0, {0.5 / self.dt_s:g}) Hz, '
                                f'got {self.cutoff_hz}')
        if not (math.isfinite(self.saturation_force_n) and self.saturation_force_n > 0.0):
            raise FtConfigError('saturation_force_n must be positive')
        if self.tare_samples < 1:
            raise FtConfigError('tare_samples must be >= 1')


class Butterworth2:
    """Second-order Butterworth low-pass per channel (bilinear transform, DF-II transposed)."""

    def __init__(self, cutoff_hz: float, dt_s: float, channels: int = 6) -> None:
        warped = math.tan(math.pi * cutoff_hz * dt_s)
        k2 = warped * warped
        norm = 1.0 + math.sqrt(2.0) * warped + k2
        self.b = np.array([k2, 2.0 * k2, k2]) / norm
        self.a = np.array([2.0 * (k2 - 1.0), 1.0 - math.sqrt(2.0) * warped + k2]) / norm
        self.state = None
        self.channels = channels

    def reset(self, value: np.ndarray) -> None:
        """Start at steady state on `value` (no start-up transient)."""
        value = np.asarray(value, dtype=float)
        # Steady state of DF-II transposed with unit DC gain.
        s2 = (self.b[2] - self.a[1]) * value
        s1 = (self.b[1] - self.a[0]) * value + s2
        self.state = [s1, s2]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample."""
        if self.state is None:
            self.reset(x)
        s1, s2 = self.state
        y = self.b[0] * x + s1
        self.state = [self.b[1] * x - self.a[0] * y + s2, self.b[2] * x - self.a[1] * y]
        return y


def rotation_z(yaw: float) -> np.ndarray:
    """Rotation matrix about z."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def wrench_to_base(wrench_sensor: np.ndarray, rotation_base_sensor: np.ndarray) -> np.ndarray:
    """Express a sensor-frame wrench in base-frame axes (same reference point)."""
    wrench_sensor = np.asarray(wrench_sensor, dtype=float)
    return np.concatenate([rotation_base_sensor @ wrench_sensor[:3],
                           rotation_base_sensor @ wrench_sensor[3:]])


class FtProcessor:
    """State of the chain: bias, filter, recent samples for taring, saturation count."""

    def __init__(self, config: FtConfig, *, seed: int) -> None:
        self.config = config
        self.rng = seeded_rng(seed, NOISE_STREAM)
        self.bias = np.zeros(6)
        self.filter = Butterworth2(config.cutoff_hz, config.dt_s)
        self.recent = deque(maxlen=config.tare_samples)
        self.saturated = False
        self.saturation_count = 0
        self.samples = 0

    def reconfigure(self, config: FtConfig) -> None:
        """Use new parameters; bias, noise stream, recent samples and counts carry over."""
        self.config = config
        self.filter = Butterworth2(config.cutoff_hz, config.dt_s)
        self.recent = deque(self.recent, maxlen=config.tare_samples)

    def process(self, raw: np.ndarray) -> np.ndarray:
        """Calibrated, tared, filtered wrench in the sensor frame for one raw sample."""
        raw = np.asarray(raw, dtype=float)
        noisy = raw + self.rng.normal(0.0, 1.0, 6) * self.config.noise_std
        decoupled = self.config.decoupling @ noisy
        limit = self.config.saturation_force_n
        self.saturated = any_true(np.abs(decoupled[:2]) > limit)
        if self.saturated:
            self.saturation_count += 1
            decoupled[:2] = clip(decoupled[:2], -limit, limit)
        self.recent.append(decoupled)
        self.samples += 1
        return self.filter(decoupled - self.bias)

    def tare(self, max_change_n: float = None, max_change_nm: float = None) -> np.ndarray:
        """Zero the current load: bias = mean of the recent decoupled samples.

        With limits: refused (FtConfigError) when the bias would change by more than
        max_change_n (force) or max_change_nm (moment): the sensor is loaded, by a contact or
        a press, which a tare would fold into the bias.
        """
        if not self.recent:
            raise FtConfigError('no samples to tare on yet')
        bias = np.mean(np.array(self.recent), axis=0)
        change = bias - self.bias
        force, moment = float(np.linalg.norm(change[:3])), float(np.linalg.norm(change[3:]))
        if (max_change_n is not None and force > max_change_n) \
                or (max_change_nm is not None and moment > max_change_nm):
            raise FtConfigError(f'sensor loaded: {force:.1f} N and {moment:.2f} N m on it '
                                f'(limits {max_change_n:g} N, {max_change_nm:g} N m); a tare '
                                'now would fold a contact into the bias: unload the tool first '
                                '(or raise tare_max_change_n for a new tool)')
        self.bias = bias
        self.filter.reset(self.recent[-1] - self.bias)
        return self.bias.copy()
