"""Robot identification as the thesis did it (ch. 3): experiment plans and their analysis.

Pure numpy. An experiment is a list of Segments (settings for the controller's raw mode, a
joint target and the reference speed toward it, a duration); a rig (offline or through the
graph) runs them and returns Samples per segment; the analysis here turns those into the
identified values. Everything is in actuator space (motor1, motor2 in N m; motor3 on the nut
travel in N; motor4 in N m), as config/identified.yaml is. The efforts analysed are what the
motors give for the commands sent, through the motor corrections as identified
(control.corrected_output): the commands are all an experiment knows.
"""

from dataclasses import dataclass, field
import math

import numpy as np

from adept_nac.control import corrected_output, IdentifiedParams, RawSettings

ACTUATORS = ('motor1', 'motor2', 'motor3', 'motor4')
EXPERIMENTS = ('motors', 'friction', 'inertia')     # in the order they build on each other
# Start pose of every experiment: joints 1 and 2 at 90 deg to each other (thesis 3.3: the
# Coriolis and centrifugal terms vanish for small motions), z mid-stroke, flange at 0.
START_Q = (0.0, math.pi / 2, -0.1, 0.0)
# The steady part of a constant-velocity sweep (averaged): speed within SPEED_BAND of the
# reference's, the first STEADY_SKIP of that run dropped; at least MIN_STEADY_SAMPLES steps.
SPEED_BAND = 0.1
STEADY_SKIP = 0.15
MIN_STEADY_SAMPLES = 100
# Friction sweeps (thesis 3.2): reference speeds per actuator (rad/s; m/s for motor 3) and
# the longest time one sweep takes at each (s); shorter sweeps where travel runs out.
SWEEP_SPEEDS = {
    0: (0.05, 0.1, 0.2, 0.35, 0.5),                              # J1: five, Stribeck dip
    1: (0.3, 0.6),                                               # J2: over its range
    2: (0.005, 0.01, 0.02, 0.03, 0.04, 0.06, 0.08, 0.1),         # J3: eight each way
    3: (0.5, 1.0, 2.0),                                          # J4: both directions
}
SWEEP_TRAVEL = (0.5, 4.0, 0.06, 3.0)       # largest travel of one sweep (rad, rad, m, rad)
SWEEP_MAX_S = 4.0
# J2 sweeps over most of its range around mid-range (its wind-up shows, thesis Fig. 3.8) and
# take longer; the others sweep around the start pose.
SWEEP_CENTRE = (None, 0.0, None, None)
SWEEP_MAX_S_PER_ACTUATOR = (SWEEP_MAX_S, 14.0, SWEEP_MAX_S, SWEEP_MAX_S)
# The Coulomb level is the intercept of a line through the sweeps at least this many times
# the slowest speed (above the Stribeck region; J1's dip is reported, not fitted).
COULOMB_FIT_FROM = (4.0, 1.0, 2.0, 1.0)
# Inertia (thesis 3.3): a sine on the reference of SINE_AMPLITUDE at SINE_HZ per actuator,
# under the PD with Coulomb feed-forward; SINE_SETTLE_S of it is not fitted, SINE_PERIODS
# are. Peak speeds 0.38 rad/s, 0.57 rad/s, 0.075 m/s, 1.9 rad/s: fast enough that stiction at
# the reversals is a small part of the effort (the fit's bias falls with the amplitude: on
# motor 1, +35% at 0.006 rad and 2 Hz, +5% at 0.024 rad, +3% at 0.03 rad and 1.5 Hz, +1.4% at
# 0.06 rad and 1 Hz; motor 2 +1.8% at 0.024 rad and 3 Hz, +0.9% at 0.06 rad and 1.5 Hz;
# measured offline), slow enough that motor 1's command stays well below its 38 N m limit.
SINE_HZ = (1.0, 1.5, 2.0, 2.0)
SINE_AMPLITUDE = (0.06, 0.06, 0.006, 0.2)        # rad, rad, m, rad
SINE_SETTLE_S = 1.0
SINE_PERIODS = 6
# A positioning move ends when the joints are within SETTLED_TOLERANCE of its target (rad,
# rad, m, rad) and slower than SETTLED_SPEED (rad/s, m/s), at least SETTLE_S after it began
# and at most POSITIONING_MAX_S (else the experiment stops: a limit or a collision).
SETTLE_S = 0.6
SETTLED_TOLERANCE = (2e-3, 2e-3, 1.5e-3, 5e-3)    # z: the raw PD holds 51 N 0.8 mm low
SETTLED_SPEED = 0.01
POSITIONING_MAX_S = 15.0


class IdentificationError(RuntimeError):
    """An experiment cannot run or its data cannot be analysed (names joint and experiment)."""


@dataclass(frozen=True)
class Segment:
    """One stretch of an experiment: raw settings, a target, the speed toward it, a duration.

    label names the data kept ('' = not kept); speed is the per-actuator reference speed
    limit (the PD's max_joint_velocity) while the reference moves to target (joint space).
    """

    label: str
    raw: RawSettings
    target: tuple
    speed: tuple
    duration_s: float
    experiment: str = ''
    actuator: int = -1
    hand: bool = False              # the hand holds the tool during the segment
    hand_target: tuple = None       # joint positions the hand moves the tool toward
    hand_speed: tuple = None        # at these joint speeds
    positioning: bool = False       # ends once settled at target (duration_s: at least)
    power_off: bool = False         # the amplifiers off (thesis 3.1's gravity level)


def positioning(target: tuple, speed: tuple, experiment: str, actuator: int, *,
                raw: RawSettings = None) -> Segment:
    """Plan a move to target that ends when the robot has settled there."""
    return Segment('', raw or RawSettings(), target, speed, SETTLE_S, experiment, actuator,
                   positioning=True)


def settled(q: np.ndarray, qd: np.ndarray, target) -> bool:
    """Whether the robot is still at a positioning move's target."""
    return bool(np.all(np.abs(np.asarray(q) - np.asarray(target)) <= SETTLED_TOLERANCE)
                and np.all(np.abs(qd) <= SETTLED_SPEED))


@dataclass
class Samples:
    """Per-step data of a segment: time (s), actuator positions, velocities, commands."""

    t: np.ndarray
    psi: np.ndarray
    psi_dot: np.ndarray
    command: np.ndarray
    q: np.ndarray = None            # joint positions (the sensor's Jacobian needs them)
    wrench: np.ndarray = None       # sensed wrench, base frame: fx, fy, fz (N), mz (N m)

    def __post_init__(self) -> None:
        n = len(self.t)
        if self.q is None:
            self.q = np.zeros((n, 4))
        if self.wrench is None:
            self.wrench = np.zeros((n, 4))
        for name in ('t', 'psi', 'psi_dot', 'command', 'q', 'wrench'):
            setattr(self, name, np.asarray(getattr(self, name), dtype=float))

    def __len__(self) -> int:
        return len(self.t)


def _speeds(actuator: int, speed: float) -> tuple:
    """Return reference speed limits: the swept actuator at speed, the others quick."""
    limits = [1.0, 1.0, 0.2, 3.0]
    limits[actuator] = speed
    return tuple(limits)


def _joint_target(psi: np.ndarray, lead_m_per_rad: float) -> tuple:
    """Joint positions of actuator positions (z = psi3 + L psi4)."""
    q = np.array(psi, dtype=float)
    q[2] = psi[2] + lead_m_per_rad * psi[3]
    return tuple(q)


def start_psi(lead_m_per_rad: float) -> np.ndarray:
    """Actuator positions of START_Q."""
    psi = np.array(START_Q, dtype=float)
    psi[2] -= lead_m_per_rad * psi[3]
    return psi


def friction_plan(actuator: int, *, lead_m_per_rad: float, speeds=None) -> list:
    """Constant-velocity sweeps of one actuator both ways, the others locked (thesis 3.2).

    Sweeps alternate direction around the start pose (each starts where the last ended), so
    the motion never drifts; labels are 'sweep/<speed>/<+|->'.
    """
    speeds = SWEEP_SPEEDS[actuator] if speeds is None else tuple(speeds)
    psi0 = start_psi(lead_m_per_rad)
    if SWEEP_CENTRE[actuator] is not None:
        psi0[actuator] = SWEEP_CENTRE[actuator]
    segments = []
    half = SWEEP_TRAVEL[actuator] / 2.0
    psi = psi0.copy()
    psi[actuator] -= half / 2.0
    segments.append(positioning(_joint_target(psi, lead_m_per_rad), _speeds(actuator, 1.0),
                                'friction', actuator))
    position = psi[actuator]
    for speed in speeds:
        travel = min(SWEEP_TRAVEL[actuator], speed * SWEEP_MAX_S_PER_ACTUATOR[actuator])
        for sign in (+1.0, -1.0):
            low, high = psi0[actuator] - travel / 2.0, psi0[actuator] + travel / 2.0
            psi[actuator] = high if sign > 0 else low
            # From wherever the last sweep ended: time for the travel, plus a settle.
            duration = abs(psi[actuator] - position) / speed + 0.3
            position = psi[actuator]
            segments.append(Segment(f"sweep/{speed:g}/{'+' if sign > 0 else '-'}",
                                    RawSettings(),
                                    _joint_target(psi, lead_m_per_rad),
                                    _speeds(actuator, speed), duration, 'friction', actuator))
    return segments


def inertia_plan(actuator: int, *, lead_m_per_rad: float, coulomb_ff: float) -> list:
    """Plan a sine on one actuator's reference under PD with Coulomb feed-forward (3.3)."""
    psi0 = start_psi(lead_m_per_rad)
    amplitude = [0.0] * 4
    amplitude[actuator] = SINE_AMPLITUDE[actuator]
    ff = [0.0] * 4
    ff[actuator] = float(coulomb_ff)
    sine = RawSettings.create(coulomb_ff=ff, sine_amplitude=amplitude,
                              sine_frequency_hz=SINE_HZ[actuator])
    target = _joint_target(psi0, lead_m_per_rad)
    return [positioning(target, _speeds(actuator, 1.0), 'inertia', actuator),
            Segment('sine', sine, target, _speeds(actuator, 1.0),
                    SINE_SETTLE_S + SINE_PERIODS / SINE_HZ[actuator], 'inertia', actuator)]


# --- motor output characterization (thesis 3.1) ------------------------------------------------
# Command levels per actuator (N m; N for motor 3), chosen so the sensor (85 N) never
# saturates: the force on the hand is the output less the gravity load, +- the friction. 0 is
# the power-off level, run with the amplifiers off (motors 3 and 4: their gravity load, eq.
# 3.1.1 with no output; a powered amplifier's output offset would read as load).
MOTOR_LEVELS = {
    0: (0.0, 2.0, 3.5, 5.0, 8.0, 12.0, 18.0, -3.5, -8.0),
    1: (0.0, 1.0, 2.5, 3.5, 5.0, 8.0, 12.0, -2.5, -8.0),
    2: (0.0, 15.0, 30.0, 45.0, 60.0, 75.0),
    3: (0.0, 0.15, 0.3, 0.6, 1.2, 2.0, 2.7, 3.2, -1.2),
}
# The corrected curves are checked at these desired outputs (the thesis repeated 3.1 with the
# corrections on: "output vs desired" should be the identity).
CHECK_LEVELS = {0: (4.0, 10.0), 1: (3.0, 8.0), 2: (30.0, 70.0), 3: (0.4, 1.5)}
# Viscous friction is written for J4 only (its sweeps' slope; thesis 3.3: viscous-dominated),
# which the controller feeds forward on planned motion; elsewhere Coulomb alone, as the thesis.
VISCOUS_FEED_FORWARD = 3
HAND_SPEED = (0.1, 0.1, 0.01, 0.5)        # the hand's quasi-static speed (rad/s, m/s)
HAND_TRAVEL = (0.12, 0.12, 0.012, 0.6)    # per sweep
SENSOR_LIMIT_N = 85.0                     # the JR3's force range (ft_sensor saturation)


def motor_plan(actuator: int, *, lead_m_per_rad: float, levels=None,
               correct=None, label: str = 'level') -> list:
    """Plan the hand moving one actuator both ways at each command level, others held (3.1).

    correct(desired) -> command applies the motor corrections (the repeat with them on);
    labels are '<label>/<level>/<+|->'. The first segment positions the robot, the hand
    grabs at the next.
    """
    levels = MOTOR_LEVELS[actuator] if levels is None else tuple(levels)
    psi0 = start_psi(lead_m_per_rad)
    hold = RawSettings()
    segments = [positioning(_joint_target(psi0, lead_m_per_rad), _speeds(actuator, 1.0),
                            'motors', actuator)]
    speed = np.array(_speeds(actuator, HAND_SPEED[actuator]))
    speed[2] = lead_m_per_rad * HAND_SPEED[3] if actuator == 3 else speed[2]
    ends = []
    for sign in (+1.0, -1.0):
        psi = psi0.copy()
        psi[actuator] += sign * HAND_TRAVEL[actuator] / 2.0
        ends.append(_joint_target(psi, lead_m_per_rad))
    servo = [True] * 4
    servo[actuator] = False
    sweep_s = HAND_TRAVEL[actuator] / HAND_SPEED[actuator]
    segments.append(Segment('', hold, segments[0].target, segments[0].speed, 0.2, 'motors',
                            actuator, hand=True, hand_target=segments[0].target,
                            hand_speed=tuple(speed)))
    # The first sweep starts from the middle: half a sweep to an end, then full ones.
    segments.append(Segment('', hold, segments[0].target, segments[0].speed, sweep_s / 2.0,
                            'motors', actuator, hand=True, hand_target=ends[1],
                            hand_speed=tuple(speed)))
    for level in levels:
        effort = [0.0] * 4
        effort[actuator] = float(correct(level) if correct is not None else level)
        raw = RawSettings.create(servo=servo, effort=effort)
        for name, end in (('+', ends[0]), ('-', ends[1])):
            segments.append(Segment(f'{label}/{level:g}/{name}', raw, segments[0].target,
                                    segments[0].speed, sweep_s + 0.25, 'motors', actuator,
                                    hand=True, hand_target=end, hand_speed=tuple(speed),
                                    power_off=level == 0.0))
    segments.append(positioning(_joint_target(psi0, lead_m_per_rad), segments[0].speed,
                                'motors', actuator))
    return segments


def sensed_actuator_effort(q: np.ndarray, wrench: np.ndarray, jacobian, lead_m_per_rad: float
                           ) -> np.ndarray:
    """Return the robot's effort on the hand per actuator: -A^T J(q)^T f_env (on the tool).

    The SCARA's sensed wrench (fx, fy, fz, mz) is the tip's task wrench (moments about a
    point on the flange axis have the same mz), so the Jacobian gives every joint's share.
    """
    tau_q = -(jacobian(q).T @ np.asarray(wrench, dtype=float))
    tau_q[3] += lead_m_per_rad * tau_q[2]        # actuator efforts: A^T tau_q
    return tau_q


@dataclass(frozen=True)
class MotorPoint:
    """One command level: the sensed efforts each way, the output and the friction (3.1)."""

    command: float
    sensed_positive: float
    sensed_negative: float
    output: float
    friction: float


@dataclass(frozen=True)
class MotorResult:
    """One actuator's characterization: the points, the gravity load, the fitted curve."""

    actuator: int
    points: tuple
    gravity: float
    gain: float                 # output per command above the dead band (motor 3: 1/scale)
    dead_band: float            # command below which nothing comes out (motors 1, 2)
    offset: float = 0.0         # motor 3: output at command 0, powered; motor 4: output -
    #                             command in its linear range
    saturation: float = 0.0     # motor 4: the largest output
    check: tuple = ()           # (desired, output) with the corrections on

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return {'actuator': ACTUATORS[self.actuator], 'gravity': self.gravity,
                'gain': self.gain, 'dead_band': self.dead_band, 'offset': self.offset,
                'saturation': self.saturation, 'points': [p.__dict__ for p in self.points],
                'check': [{'desired': d, 'output': o} for d, o in self.check]}


def steady_effort(samples: Samples, actuator: int, speed: float, jacobian,
                  lead_m_per_rad: float, what: str) -> float:
    """Mean sensed effort of one actuator over the steady part of a hand sweep."""
    steady = steady_run(samples.psi_dot[:, actuator], speed) if len(samples) else []
    if len(steady) < MIN_STEADY_SAMPLES:
        raise IdentificationError(f'{what}: the hand did not move the joint steadily '
                                  f'({len(steady)} steady samples)')
    force = np.abs(samples.wrench[steady, :3]).max() if len(steady) else 0.0
    if force >= SENSOR_LIMIT_N - 1e-6:
        raise IdentificationError(f'{what}: the sensor saturated ({force:.1f} N)')
    efforts = [sensed_actuator_effort(samples.q[i], samples.wrench[i], jacobian,
                                      lead_m_per_rad)[actuator] for i in steady]
    return float(np.mean(efforts))


def analyse_motor(actuator: int, data: dict, *, jacobian, lead_m_per_rad: float,
                  label: str = 'level') -> tuple:
    """Eq. (3.1.4), (3.1.5) per level: [(command, output, friction, sensed +, sensed -)].

    The load is the power-off level's (command 0): the output there is nothing, so the mean
    sensed effort is minus the load (eq. 3.1.1): gravity on motors 3 and 4.
    """
    name = ACTUATORS[actuator]
    levels = sorted({float(k.split('/')[1]) for k in data if k.startswith(label + '/')})
    if not levels:
        raise IdentificationError(f'{name} motors: no data')
    rows = []
    speed = HAND_SPEED[actuator]
    for level in levels:
        what = f'{name} motors at command {level:g}'
        up = steady_effort(data[f'{label}/{level:g}/+'], actuator, speed, jacobian,
                           lead_m_per_rad, what)
        down = steady_effort(data[f'{label}/{level:g}/-'], actuator, speed, jacobian,
                             lead_m_per_rad, what)
        # Moving +, friction opposes the motion: the robot pushes the hand with output - f.
        mean, half = split_both_ways(up, down)
        rows.append((level, mean, -half, up, down))
    return rows


def fit_motor(actuator: int, rows: list) -> MotorResult:
    """Fit the motor curve's parameters to the levels (thesis 3.1.2, 3.1.3)."""
    # The power-off level's load: gravity on motors 3 and 4; on motor 2 its belt's wind-up at
    # the pose (thesis 3.2), which would otherwise read as a dead band.
    off = [r for r in rows if r[0] == 0.0]
    if not off:
        raise IdentificationError(f'{ACTUATORS[actuator]} motors: no power-off level')
    gravity = -off[0][1]
    points = tuple(MotorPoint(c, up, down, mean + gravity, friction)
                   for c, mean, friction, up, down in rows)
    c = np.array([abs(p.command) for p in points])
    out = np.array([abs(p.output) for p in points])
    dead_band = offset = saturation = 0.0
    if actuator < 2:
        # Above the dead band the curve is a line: output = gain (|c| - dead band).
        live = out > 0.3
        if np.count_nonzero(live) < 2:
            raise IdentificationError(f'{ACTUATORS[actuator]} motors: no output above the '
                                      'dead band')
        gain, intercept = np.polyfit(c[live], out[live], 1)
        dead_band = max(-intercept / gain, 0.0)
    elif actuator == 2:
        # A line, its intercept the powered amplifier's output offset (the levels' outputs
        # are measured against the power-off load, which has none).
        live = c > 0.0
        if np.count_nonzero(live) < 2:
            raise IdentificationError('motor3 motors: too few powered levels')
        gain, offset = np.polyfit(c[live], out[live], 1)
    else:
        # Motor 4: a +offset in its mid range, saturated at the top.
        saturation = float(out.max())
        mid = (c >= 0.5) & (out < 0.9 * saturation)
        if np.count_nonzero(mid) < 2:
            raise IdentificationError('motor4 motors: too few levels in the linear range')
        gain, intercept = np.polyfit(c[mid], out[mid], 1)
        offset = float(np.mean(out[mid] - c[mid]))
    return MotorResult(actuator, points, float(gravity), float(gain), float(dead_band),
                       float(offset), float(saturation))


def corrections(motors: dict, base: IdentifiedParams) -> dict:
    """identified.yaml's correction fields from the fits (eq. 3.1.7, 3.1.8 and 3.1.3)."""
    dead = list(map(float, base.dead_band))
    values = {'motor3_scale': float(base.motor3_scale),
              'motor3_offset': float(base.motor3_offset),
              'motor4_offset': float(base.motor4_offset),
              'motor4_threshold': float(base.motor4_threshold)}
    for actuator, result in motors.items():
        if actuator < 2:
            dead[actuator] = round(result.dead_band, 3)
        elif actuator == 2:
            values['motor3_scale'] = round(1.0 / result.gain, 4)
            values['motor3_offset'] = round(result.offset, 2)
        else:
            values['motor4_offset'] = round(result.offset, 3)
            # Below the offset line's start the output is about twice the command (thesis:
            # "half of it below 0.6 N m"): the two meet at twice the offset.
            values['motor4_threshold'] = round(2.0 * result.offset, 3)
    values['dead_band'] = dead
    return values


# --- analysis ------------------------------------------------------------------------------
def split_both_ways(effort_positive: float, effort_negative: float) -> tuple:
    """Eq. (3.1.4), (3.1.5) of the thesis: (load, friction) from the two directions' efforts.

    Moving quasi-statically with w > 0 the effort is load + friction, with w < 0 load -
    friction, so the load is half the sum and the friction half the difference.
    """
    return ((effort_positive + effort_negative) / 2.0,
            (effort_positive - effort_negative) / 2.0)


@dataclass(frozen=True)
class SweepPoint:
    """One speed's result: the mean efforts each way, the load and the friction (eq. 3.1.4-5)."""

    speed: float
    effort_positive: float
    effort_negative: float
    load: float
    friction: float


@dataclass(frozen=True)
class FrictionResult:
    """One actuator's sweeps: per speed, the fit friction = coulomb + viscous * speed."""

    actuator: int
    points: tuple
    coulomb: float
    viscous: float
    load: float
    position_slope: float = 0.0     # effort per unit travel (J2: its wind-up, 3.2)

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return {'actuator': ACTUATORS[self.actuator], 'coulomb': self.coulomb,
                'viscous': self.viscous, 'load': self.load,
                'position_slope': self.position_slope,
                'points': [p.__dict__ for p in self.points]}


def steady_run(speed_samples: np.ndarray, speed: float) -> np.ndarray:
    """Return the steady part of a sweep: the longest run within SPEED_BAND of the speed.

    Its first STEADY_SKIP is dropped too (the PD's settling after the reference's start).
    """
    inside = np.abs(np.abs(speed_samples) - speed) <= SPEED_BAND * speed
    best, start = (0, 0), None
    for i, flag in enumerate(np.append(inside, False)):
        if flag and start is None:
            start = i
        elif not flag and start is not None:
            if i - start > best[1] - best[0]:
                best = (start, i)
            start = None
    first, stop = best
    first += int(STEADY_SKIP * (stop - first))
    return np.arange(first, stop)


def sweep_effort(samples: Samples, actuator: int, ident: IdentifiedParams, *,
                 speed: float) -> tuple:
    """Mean motor effort over a constant-velocity sweep's steady part, and its slope.

    The slope (effort per rad or m of travel) shows a position-dependent load, such as J2's
    belt wind-up (thesis 3.2); the mean over a sweep is its mid-range value.
    """
    steady = steady_run(samples.psi_dot[:, actuator], speed) if len(samples) else []
    if len(steady) < MIN_STEADY_SAMPLES:
        raise IdentificationError(
            f'{ACTUATORS[actuator]} friction sweep at {speed:g}: the joint did not hold the '
            f'commanded speed ({len(steady)} steady samples; a limit, a collision or a '
            f'saturated command?)')
    outputs = np.array([corrected_output(c, ident)[actuator] for c in samples.command[steady]])
    slope = np.polyfit(samples.psi[steady, actuator], outputs, 1)[0]
    return float(np.mean(outputs)), float(slope)


def analyse_friction(actuator: int, data: dict, ident: IdentifiedParams) -> FrictionResult:
    """Friction and load per speed (eq. 3.1.4, 3.1.5), and the Coulomb-viscous line fit."""
    points = []
    speeds = sorted({float(label.split('/')[1]) for label in data if label.startswith('sweep/')})
    if not speeds:
        raise IdentificationError(f'{ACTUATORS[actuator]} friction: no data')
    slopes = []
    for speed in speeds:
        up, slope_up = sweep_effort(data[f'sweep/{speed:g}/+'], actuator, ident, speed=speed)
        down, slope_down = sweep_effort(data[f'sweep/{speed:g}/-'], actuator, ident,
                                        speed=speed)
        slopes += [slope_up, slope_down]
        load, friction = split_both_ways(up, down)
        points.append(SweepPoint(speed, up, down, load, friction))
    fit = [p for p in points if p.speed >= COULOMB_FIT_FROM[actuator] * speeds[0] - 1e-12]
    v = np.array([p.speed for p in fit])
    f = np.array([p.friction for p in fit])
    if len(fit) >= 2:
        viscous, coulomb = np.polyfit(v, f, 1)
        viscous = max(float(viscous), 0.0)
        coulomb = float(np.mean(f - viscous * v))
    else:
        viscous, coulomb = 0.0, float(f[0])
    load = float(np.mean([p.load for p in points]))
    return FrictionResult(actuator, tuple(points), coulomb, viscous, load,
                          float(np.median(slopes)))


@dataclass(frozen=True)
class SineFit:
    """x(t) = a sin(w t) + b cos(w t) + c + d t, by linear least squares."""

    omega: float
    a: float
    b: float
    c: float
    d: float

    @property
    def amplitude(self) -> float:
        """Amplitude of the sinusoid."""
        return math.hypot(self.a, self.b)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Evaluate the fit."""
        w = self.omega
        return self.a * np.sin(w * t) + self.b * np.cos(w * t) + self.c + self.d * t


def fit_sine(t: np.ndarray, x: np.ndarray, omega: float) -> SineFit:
    """Fit a sine of known frequency (plus offset and drift) by linear regression (3.3.1)."""
    t = np.asarray(t, dtype=float)
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t), t])
    coefficients, *_ = np.linalg.lstsq(basis, np.asarray(x, dtype=float), rcond=None)
    return SineFit(omega, *map(float, coefficients))


def inertia_from_fits(position: SineFit, torque: SineFit) -> tuple:
    """Eq. (3.3.7) of the thesis: I = amplitude(torque in phase with accel) / amplitude(accel).

    The position fit differentiated twice gives the acceleration -w^2 (a sin + b cos); the
    torque's component in phase with it is inertial, the one in quadrature (in phase with
    the velocity) viscous. Returns (inertia, viscous coefficient).
    """
    w = position.omega
    amplitude = position.amplitude
    if amplitude <= 0.0:
        raise IdentificationError('the position did not oscillate')
    # Unit phasors (sin, cos coefficients) of acceleration and velocity.
    accel = np.array([-position.a, -position.b]) / amplitude
    velocity = np.array([-position.b, position.a]) / amplitude
    tau = np.array([torque.a, torque.b])
    inertia = float(tau @ accel) / (amplitude * w * w)
    viscous = float(tau @ velocity) / (amplitude * w)
    return inertia, viscous


@dataclass(frozen=True)
class InertiaResult:
    """One actuator's sine test: the fits, the inertia and the viscous coefficient."""

    actuator: int
    inertia: float
    viscous: float
    frequency_hz: float
    position_amplitude: float
    torque_amplitude: float
    position_fit: SineFit = field(repr=False, default=None)
    torque_fit: SineFit = field(repr=False, default=None)
    t: np.ndarray = field(repr=False, default=None)             # the fitted data, for plots
    position: np.ndarray = field(repr=False, default=None)
    effort: np.ndarray = field(repr=False, default=None)

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return {'actuator': ACTUATORS[self.actuator], 'inertia': self.inertia,
                'viscous': self.viscous, 'frequency_hz': self.frequency_hz,
                'position_amplitude': self.position_amplitude,
                'torque_amplitude': self.torque_amplitude}


def analyse_inertia(actuator: int, samples: Samples, ident: IdentifiedParams) -> InertiaResult:
    """Fit the sine test's position and effort and apply eq. (3.3.7)."""
    if len(samples) == 0:
        raise IdentificationError(f'{ACTUATORS[actuator]} inertia: no data')
    t = samples.t - samples.t[0]
    keep = t >= SINE_SETTLE_S
    if np.count_nonzero(keep) < 100:
        raise IdentificationError(f'{ACTUATORS[actuator]} inertia: too little data '
                                  f'({np.count_nonzero(keep)} samples after the settle)')
    omega = 2.0 * math.pi * SINE_HZ[actuator]
    # Phase reference: the sine's own start (the segment's first sample).
    tt = t[keep]
    position = fit_sine(tt, samples.psi[keep, actuator], omega)
    outputs = np.array([corrected_output(c, ident)[actuator] for c in samples.command[keep]])
    torque = fit_sine(tt, outputs, omega)
    inertia, viscous = inertia_from_fits(position, torque)
    if not inertia > 0.0:
        raise IdentificationError(f'{ACTUATORS[actuator]} inertia: the effort is not in phase '
                                  f'with the acceleration (fit gave {inertia:.4g})')
    return InertiaResult(actuator, inertia, viscous, SINE_HZ[actuator], position.amplitude,
                         torque.amplitude, position, torque, tt, samples.psi[keep, actuator],
                         outputs)


def updated_identified(base: dict, *, motors: dict = None, friction: dict = None,
                       inertia: dict = None, conservative: bool = True) -> dict:
    """config/identified.yaml's structure with the identified values in place of base's.

    motors, friction, inertia: {actuator: MotorResult | FrictionResult | InertiaResult}.
    conservative (the thesis' choice, 3.2): never over-compensate. The Coulomb value is the
    lowest credible one (the fitted line's intercept or the least friction measured,
    whichever is lower) and a gravity load the smaller of the power-off and the sweeps'
    values, rounded toward zero to 0.1 N (0.01 N m), J4's viscous coefficient rounded down
    to 0.01: compensation a little short is safe, too much is not.
    """
    data = dict(base)
    coulomb = list(map(float, data['coulomb_friction']))
    viscous = list(map(float, data.get('viscous_friction', [0.0] * 4)))
    gravity = list(map(float, data['gravity_load']))
    inertias = list(map(float, data['inertia']))
    if motors:
        data.update(corrections(motors, IdentifiedParams.from_dict(base)))
    loads = {}
    for actuator, result in (motors or {}).items():
        if actuator >= 2:
            loads.setdefault(actuator, []).append(result.gravity)
    for actuator, result in (friction or {}).items():
        value = result.coulomb
        if conservative:
            value = min(value, min(p.friction for p in result.points))
        coulomb[actuator] = round(max(value, 0.0), 4)
        if actuator >= 2:          # only J3 and J4 carry a gravity load (the SCARA's axes)
            loads.setdefault(actuator, []).append(result.load)
        if actuator == VISCOUS_FEED_FORWARD:
            viscous[actuator] = round(math.floor(max(result.viscous, 0.0) / 0.01) * 0.01
                                      if conservative else result.viscous, 4)
    for actuator, values in loads.items():
        step = 0.1 if actuator == 2 else 0.01
        if conservative:
            load = min(values, key=abs)
            gravity[actuator] = round(math.floor(abs(load) / step) * step
                                      * math.copysign(1.0, load), 4)
        else:
            gravity[actuator] = round(float(np.mean(values)), 4)
    for actuator, result in (inertia or {}).items():
        inertias[actuator] = round(result.inertia, 5)
    data.update(coulomb_friction=coulomb, gravity_load=gravity, inertia=inertias,
                viscous_friction=viscous)
    return data
