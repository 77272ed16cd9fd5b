"""Reusable continuous behaviours (thesis 5.4-5.5), parameterized, shared by every layer/task.

Each one turns the sensed state into a controller command every tick: the attractor (pose
and velocity) and the per-axis force override (the constant presses of the thesis). A
behaviour that finishes sets `status`; guards of the automaton read it.
"""

from abc import ABC, abstractmethod
import math

import numpy as np

from assembly_supervisor.automaton import Behaviour, Command, Context, NAN4


def press(force_down_n: float) -> np.ndarray:
    """Force override: the spring in x, y, yaw; a constant downward force in z."""
    force = NAN4.copy()
    force[2] = -abs(float(force_down_n))
    return force


class Pressing(Behaviour):
    """Base of the behaviours that press down: tracks whether the press is established.

    `pressed` turns true once the sensed force has reached `established_n` in this state, so
    that the force still building up on entry is never read as a lost contact.
    """

    def __init__(self, force_n: float, established_n: float) -> None:
        super().__init__()
        self.force_n = float(force_n)
        self.established_n = float(established_n)
        self.pressed = False
        self.low_since = None

    def start(self, ctx: Context) -> None:
        """Enter: the press is not established yet."""
        super().start(ctx)
        self.pressed = False
        self.low_since = None

    def observe(self, ctx: Context, low_n: float) -> None:
        """Track the press and since when the sensed force has been below low_n."""
        if ctx.fz >= self.established_n:
            self.pressed = True
        if self.pressed and ctx.fz < low_n:
            if self.low_since is None:
                self.low_since = ctx.sense.t
        else:
            self.low_since = None

    def lost_contact_for(self, ctx: Context) -> float:
        """Seconds the force has been low after the press was established (0: not low)."""
        return 0.0 if self.low_since is None else ctx.sense.t - self.low_since + 1e-9


class Move(Behaviour):
    """Press down with a constant force, x, y and yaw held where they were on entry (M_i)."""

    def __init__(self, force_n: float) -> None:
        super().__init__()
        self.force_n = float(force_n)

    def tick(self, ctx: Context) -> Command:
        """Constant down force, springs elsewhere."""
        return Command(pose=self.hold.copy(), force=press(self.force_n))


class GoTo(Pressing):
    """Slide to a point at constant speed while pressing (Search Initialization).

    target(ctx) gives the xy; status 'arrived' when the attractor gets there.
    """

    STATUSES = ('arrived',)

    def __init__(self, target, *, speed_m_s: float, force_n: float, established_n: float,
                 low_n: float) -> None:
        super().__init__(force_n, established_n)
        self.target = target
        self.speed = float(speed_m_s)
        self.low_n = float(low_n)
        self.start_xy = None
        self.goal = None

    def start(self, ctx: Context) -> None:
        """Start from where the last attractor (or the robot) is."""
        super().start(ctx)
        last = ctx.last_command
        origin = ctx.sense.pose if last is None else last.pose
        self.start_xy = np.array(origin[:2], float)
        self.goal = np.array(self.target(ctx), float)

    def tick(self, ctx: Context) -> Command:
        """Attractor along the straight line, constant speed."""
        self.observe(ctx, self.low_n)
        delta = self.goal - self.start_xy
        length = float(np.linalg.norm(delta))
        travelled = self.speed * (ctx.sense.t - self.t0)
        velocity = np.zeros(4)
        if travelled >= length:
            xy = self.goal
            self.status = 'arrived'
        else:
            direction = delta / length
            xy = self.start_xy + direction * travelled
            velocity[:2] = direction * self.speed
        return Command(pose=np.array([xy[0], xy[1], self.hold[2], self.hold[3]]),
                       velocity=velocity, force=press(self.force_n))


class SearchPath(ABC):
    """A search path around a centre, by arc length s (m): point(s), tangent(s), end."""

    @abstractmethod
    def point(self, s: float) -> np.ndarray:
        """Offset from the centre at arc length s."""

    @abstractmethod
    def tangent(self, s: float) -> np.ndarray:
        """Return the unit direction of motion at s."""

    @abstractmethod
    def exhausted(self, s: float) -> bool:
        """Whether the path has covered its whole range at s."""


class RectangularPath(SearchPath):
    """Square spiral of growing side (thesis Fig. 5.6): legs of 1, 1, 2, 2, 3, 3... spacings."""

    DIRECTIONS = ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))

    def __init__(self, spacing_m: float, half_range_m: float) -> None:
        if not spacing_m > 0.0 or not half_range_m > 0.0:
            raise ValueError('a rectangular search needs a positive spacing and range')
        self.spacing = float(spacing_m)
        self.half_range = float(half_range_m)

    def _leg(self, s: float) -> tuple:
        corner = np.zeros(2)
        k = 0
        while True:
            length = self.spacing * (k // 2 + 1)
            if s <= length:
                return k, corner, s
            corner = corner + np.array(self.DIRECTIONS[k % 4]) * length
            s -= length
            k += 1

    def point(self, s: float) -> np.ndarray:
        """Offset from the centre at arc length s."""
        k, corner, along = self._leg(s)
        return corner + np.array(self.DIRECTIONS[k % 4]) * along

    def tangent(self, s: float) -> np.ndarray:
        """Return the unit direction of motion at s."""
        return np.array(self.DIRECTIONS[self._leg(s)[0] % 4])

    def exhausted(self, s: float) -> bool:
        """Past the square of half side half_range."""
        return bool(np.max(np.abs(self.point(s))) > self.half_range + 1e-12)


class SpiralPath(SearchPath):
    """Archimedean spiral r = pitch * phi / 2 pi, constant speed along it (an improvement)."""

    def __init__(self, pitch_m: float, radius_m: float) -> None:
        if not pitch_m > 0.0 or not radius_m > 0.0:
            raise ValueError('a spiral search needs a positive pitch and radius')
        self.b = float(pitch_m) / (2 * math.pi)
        self.radius = float(radius_m)

    def phi(self, s: float) -> float:
        """Angle at arc length s (Newton on s(phi) = b/2 (phi sqrt(1+phi^2) + asinh phi))."""
        if s <= 0.0:
            return 0.0
        phi = math.sqrt(2.0 * s / self.b)
        for _ in range(20):
            f = self.b / 2 * (phi * math.sqrt(1 + phi * phi) + math.asinh(phi)) - s
            phi -= f / (self.b * math.sqrt(1 + phi * phi))
            if abs(f) < 1e-12:
                break
        return phi

    def point(self, s: float) -> np.ndarray:
        """Offset from the centre at arc length s."""
        phi = self.phi(s)
        return self.b * phi * np.array([math.cos(phi), math.sin(phi)])

    def tangent(self, s: float) -> np.ndarray:
        """Return the unit direction of motion at s."""
        phi = self.phi(s)
        d = np.array([math.cos(phi) - phi * math.sin(phi), math.sin(phi) + phi * math.cos(phi)])
        return d / np.linalg.norm(d)

    def exhausted(self, s: float) -> bool:
        """Past the radius."""
        return self.b * self.phi(s) > self.radius


class PathSearch(Pressing):
    """Move the attractor along a search path while pressing (Rectangular or spiral search).

    The search variables live in ctx.memory[memory_key] ({'centre', 's'}): when the state
    is left and re-entered without a reset, the search continues where it stopped.
    status 'exhausted' when the path has covered its range. With blocked_lag_m, the
    variables also count the seconds searched ('searched_s') and those spent held back more
    than blocked_lag_m from the attractor ('blocked_s': the part cannot follow its path).
    """

    STATUSES = ('exhausted',)

    def __init__(self, path_for, *, speed_m_s, force_n: float, established_n: float,
                 low_n: float, memory_key: str = 'search', blocked_lag_m: float = None) -> None:
        super().__init__(force_n, established_n)
        self.path_for = path_for          # ctx -> SearchPath (may depend on the layer)
        self.speed_for = speed_m_s if callable(speed_m_s) else (lambda ctx: speed_m_s)
        self.low_n = float(low_n)
        self.key = memory_key
        self.blocked_lag_m = blocked_lag_m
        self.path = None
        self.speed = 0.0
        self.last_t = None
        self.yaw = 0.0

    def start(self, ctx: Context) -> None:
        """Continue the stored search variables (the centre must be set in memory)."""
        super().start(ctx)
        variables = ctx.memory.get(self.key)
        if variables is None or 'centre' not in variables:
            raise RuntimeError(f"search started without a centre in memory['{self.key}']")
        variables.setdefault('s', 0.0)
        self.path = self.path_for(ctx)
        self.speed = float(self.speed_for(ctx))
        self.last_t = ctx.sense.t
        self.yaw = float(ctx.sense.pose[3])

    def tick(self, ctx: Context) -> Command:
        """Advance along the path by speed * dt."""
        self.observe(ctx, self.low_n)
        variables = ctx.memory[self.key]
        dt = max(0.0, ctx.sense.t - self.last_t)
        variables['s'] += self.speed * dt
        self.last_t = ctx.sense.t
        s = variables['s']
        if self.path.exhausted(s):
            self.status = 'exhausted'
        xy = np.asarray(variables['centre']) + self.path.point(s)
        if self.blocked_lag_m is not None:
            variables['searched_s'] = variables.get('searched_s', 0.0) + dt
            if np.hypot(*(xy - ctx.sense.pose[:2])) > self.blocked_lag_m:
                variables['blocked_s'] = variables.get('blocked_s', 0.0) + dt
        velocity = np.zeros(4)
        if self.status is None:
            velocity[:2] = self.path.tangent(s) * self.speed
        return Command(pose=np.array([xy[0], xy[1], self.hold[2], self.yaw]),
                       velocity=velocity, force=press(self.force_n))

    def current_point(self, ctx: Context) -> np.ndarray:
        """Return the xy where the stored search stands (to resume from)."""
        variables = ctx.memory[self.key]
        return np.asarray(variables['centre']) + self.path_for(ctx).point(variables['s'])


class BoundaryLocation(Behaviour):
    """Drag the peg +x, -x, +y, -y until the sensed force passes a threshold (thesis 5.5.1.1).

    No downward force: z is held by its spring at the entry height. Each boundary is where
    the peg stood when the force along the drag passed force_n; the centre is the middle of
    the four. status 'located' (memory['boundaries'], memory['centre']) or 'failed' when a
    drag travels max_travel_m without meeting a wall.
    """

    STATUSES = ('located', 'failed')

    DIRECTIONS = ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))

    def __init__(self, *, speed_m_s: float, force_n: float, max_travel_m: float) -> None:
        super().__init__()
        self.speed = float(speed_m_s)
        self.force_n = float(force_n)
        self.max_travel = float(max_travel_m)
        self.leg = 0
        self.origin = None
        self.found = []

    def start(self, ctx: Context) -> None:
        """First drag, +x, from the robot's pose."""
        super().start(ctx)
        self.leg = 0
        self.found = []
        self._leg_start(ctx)

    def _leg_start(self, ctx: Context) -> None:
        self.origin = np.array(ctx.sense.pose[:2], float)
        self.t0 = ctx.sense.t

    def tick(self, ctx: Context) -> Command:
        """Drag along the current direction; on the wall, record it and turn."""
        if self.status is not None:
            return Command(pose=np.array([*ctx.sense.pose[:2], self.hold[2], self.hold[3]]))
        direction = np.array(self.DIRECTIONS[self.leg])
        # The wall pushes back against the drag: the sensed force opposes the direction.
        against = -float(np.dot(ctx.sense.wrench[:2], direction))
        travelled = self.speed * (ctx.sense.t - self.t0)
        if against > self.force_n:
            axis = 0 if self.leg < 2 else 1
            self.found.append(float(ctx.sense.pose[axis]))
            self.leg += 1
            if self.leg == 4:
                bounds = {'x_max': self.found[0], 'x_min': self.found[1],
                          'y_max': self.found[2], 'y_min': self.found[3]}
                ctx.memory['boundaries'] = bounds
                ctx.memory['centre'] = ((bounds['x_max'] + bounds['x_min']) / 2,
                                        (bounds['y_max'] + bounds['y_min']) / 2)
                self.status = 'located'
                return Command(pose=np.array([*ctx.sense.pose[:2], self.hold[2],
                                              self.hold[3]]))
            self._leg_start(ctx)
            direction = np.array(self.DIRECTIONS[self.leg])
            travelled = 0.0
        elif travelled > self.max_travel:
            self.status = 'failed'
            ctx.memory['reason'] = (f'boundary location: no wall within '
                                    f'{self.max_travel * 1e3:.0f} mm along '
                                    f"{'+x -x +y -y'.split()[self.leg]}")
        xy = self.origin + direction * travelled
        velocity = np.zeros(4)
        velocity[:2] = direction * self.speed
        return Command(pose=np.array([xy[0], xy[1], self.hold[2], self.hold[3]]),
                       velocity=velocity)


class RotationalSearch(Pressing):
    """Turn the peg back and forth about z while pressing (thesis 5.6: the keyed peg).

    The yaw attractor sweeps +amplitude, -amplitude, ... around the entry yaw at a constant
    rate for `sweeps` half-sweeps; status 'exhausted' after them, 'blocked' when the sensed
    z moment passes moment_limit_nm (a stop, as in layer identification).
    """

    STATUSES = ('exhausted', 'blocked')

    def __init__(self, *, amplitude_rad: float, rate_rad_s: float, sweeps: int,
                 force_n: float, established_n: float, moment_limit_nm: float) -> None:
        super().__init__(force_n, established_n)
        self.amplitude = float(amplitude_rad)
        self.rate = float(rate_rad_s)
        self.sweeps = int(sweeps)
        self.moment_limit = float(moment_limit_nm)

    def tick(self, ctx: Context) -> Command:
        """Triangle wave of the yaw attractor."""
        self.observe(ctx, 0.0)
        angle = self.rate * (ctx.sense.t - self.t0)
        period = 4 * self.amplitude
        if abs(ctx.sense.wrench[3]) > self.moment_limit:
            self.status = 'blocked'
        if angle >= self.amplitude * (2 * self.sweeps - 1):
            self.status = self.status or 'exhausted'
        phase = (angle + self.amplitude) % period
        offset = phase - self.amplitude if phase < 2 * self.amplitude \
            else 3 * self.amplitude - phase
        rate = self.rate if phase < 2 * self.amplitude else -self.rate
        pose = self.hold.copy()
        pose[3] += offset
        velocity = np.zeros(4)
        if self.status is None:
            velocity[3] = rate
        return Command(pose=pose, velocity=velocity, force=press(self.force_n))


class Retract(Behaviour):
    """Lift the tool at constant speed by `height_m`, x, y, yaw held; status 'arrived'.

    delay_s: hold still that long first; gripper: the gripper command sent throughout.
    """

    STATUSES = ('arrived',)

    def __init__(self, *, height_m: float, speed_m_s: float, delay_s: float = 0.0,
                 gripper=None) -> None:
        super().__init__()
        self.height = float(height_m)
        self.speed = float(speed_m_s)
        self.delay = float(delay_s)
        self.gripper = gripper

    def tick(self, ctx: Context) -> Command:
        """Attractor rising to hold z + height."""
        rise = self.speed * max(0.0, ctx.sense.t - self.t0 - self.delay)
        pose = self.hold.copy()
        velocity = np.zeros(4)
        if rise >= self.height:
            pose[2] += self.height
            self.status = 'arrived'
        else:
            pose[2] += rise
            if ctx.sense.t - self.t0 >= self.delay:
                velocity[2] = self.speed
        return Command(pose=pose, velocity=velocity, gripper=self.gripper)


class ReleaseAndDepart(Retract):
    """Open the gripper, wait settle_s for the part to settle, then retract clear of it."""

    def __init__(self, *, height_m: float, speed_m_s: float, settle_s: float) -> None:
        super().__init__(height_m=height_m, speed_m_s=speed_m_s, delay_s=settle_s,
                         gripper=False)


class Hold(Behaviour):
    """Hold the pose of entry, springs only (waiting, approach end)."""

    def __init__(self) -> None:
        super().__init__()

    def tick(self, ctx: Context) -> Command:
        """Return the same pose every tick."""
        return Command(pose=self.hold.copy())


class Approach(Behaviour):
    """Travel to a pose (x, y, z, yaw) at constant speed, springs only; status 'arrived'."""

    STATUSES = ('arrived',)

    def __init__(self, target, *, speed_m_s: float) -> None:
        super().__init__()
        self.target = target
        self.speed = float(speed_m_s)
        self.goal = None

    def start(self, ctx: Context) -> None:
        """From the robot's pose."""
        super().start(ctx)
        self.goal = np.array(self.target(ctx), float)

    def tick(self, ctx: Context) -> Command:
        """Straight line in x, y, z; yaw interpolated."""
        delta = self.goal - self.hold
        length = float(np.linalg.norm(delta[:3]))
        travelled = self.speed * (ctx.sense.t - self.t0)
        if length < 1e-9 or travelled >= length:
            self.status = 'arrived'
            return Command(pose=self.goal.copy())
        fraction = travelled / length
        velocity = delta / length * self.speed
        return Command(pose=self.hold + delta * fraction, velocity=velocity)


def triangle(phase: float, amplitude: float) -> tuple:
    """(offset, sign of motion) of a triangle wave of this amplitude at a phase (rad of travel).

    Starts at 0 moving up, turns at +amplitude and -amplitude.
    """
    period = 4 * amplitude
    phase = (phase + amplitude) % period
    if phase < 2 * amplitude:
        return phase - amplitude, 1.0
    return 3 * amplitude - phase, -1.0


def smooth_triangle(t: float, amplitude: float, rate: float, accel: float) -> tuple:
    """(offset, velocity) of a yaw wave: a triangle whose turns are taken at a bounded accel.

    At t = 0 the wave is at 0 moving up at rate (as triangle()); it sweeps between -amplitude
    and +amplitude at rate, slowing down to rest at each end and speeding up again at accel
    (rad/s^2). accel <= 0 is the plain triangle (the velocity reverses at once). A sweep too
    short to reach rate peaks at sqrt(2 amplitude accel).
    """
    if accel <= 0.0:
        offset, sign = triangle(rate * t, amplitude)
        return offset, sign * rate
    rate = min(rate, math.sqrt(2.0 * amplitude * accel))
    t_ramp = rate / accel
    ramp = rate * t_ramp / 2.0                  # travel while speeding up (or slowing down)
    half = 2.0 * t_ramp + (2.0 * amplitude - 2.0 * ramp) / rate
    u = (t + half / 2.0) % (2.0 * half)
    sign = 1.0
    if u >= half:
        u -= half
        sign = -1.0
    if u < t_ramp:
        offset, velocity = -amplitude + accel * u * u / 2.0, accel * u
    elif u < half - t_ramp:
        offset, velocity = -amplitude + ramp + rate * (u - t_ramp), rate
    else:
        w = half - u
        offset, velocity = amplitude - accel * w * w / 2.0, accel * w
    return sign * offset, sign * velocity


class SpiralYawSearch(Behaviour):
    """The thesis' blind 3-D search (4.3.1): an x-y spiral and a yaw oscillation, z on a spring.

    z: the attractor goes down from the entry height at descent_speed_m_s to depth_z (an
    absolute height, well below the part) and stays there, so that a soft virtual spring
    presses, with no switching law (the ramp keeps the landing gentle). x-y: an Archimedean
    spiral of pitch_m (no wider than the assembly tolerance, so every voxel is visited) around
    centre_xy out to radius_m at speed_m_s, started again from the centre each time it is
    exhausted (the soft springs let the robot deviate, so one pass is not exhaustive); the
    passes are counted in memory['search_cycles']. yaw: a triangle wave of amplitude_rad
    around the entry yaw at rate_rad_s, its turns taken at reversal_accel_rad_s2 (0: at once;
    smooth_triangle). progress(ctx) is called every tick (the assembly's depth bookkeeping).
    """

    STATUSES = ()

    def __init__(self, *, centre_xy, depth_z, radius_m: float, pitch_m: float,
                 speed_m_s: float, amplitude_rad: float, rate_rad_s: float,
                 descent_speed_m_s: float = 0.02, reversal_accel_rad_s2: float = 0.0,
                 progress=None) -> None:
        super().__init__()
        self.centre_xy = centre_xy
        self.reversal_accel = float(reversal_accel_rad_s2)
        self.depth_z = depth_z
        self.descent = float(descent_speed_m_s)
        self.path = SpiralPath(pitch_m, radius_m)
        self.speed = float(speed_m_s)
        self.amplitude = float(amplitude_rad)
        self.rate = float(rate_rad_s)
        self.progress = progress
        self.s = 0.0
        self.last_t = None
        self.yaw0 = 0.0

    def start(self, ctx: Context) -> None:
        """Start at the centre of the spiral with the yaw the robot has."""
        super().start(ctx)
        self.s = 0.0
        self.last_t = ctx.sense.t
        self.yaw0 = float(ctx.sense.pose[3])
        ctx.memory.setdefault('search_cycles', 0)

    def tick(self, ctx: Context) -> Command:
        """Advance along the spiral and the yaw wave."""
        if self.progress is not None:
            self.progress(ctx)
        self.s += self.speed * max(0.0, ctx.sense.t - self.last_t)
        self.last_t = ctx.sense.t
        if self.path.exhausted(self.s):
            self.s = 0.0
            ctx.memory['search_cycles'] += 1
        xy = np.asarray(self.centre_xy(ctx) if callable(self.centre_xy) else self.centre_xy,
                        float) + self.path.point(self.s)
        offset, yaw_rate = smooth_triangle(ctx.sense.t - self.t0, self.amplitude, self.rate,
                                           self.reversal_accel)
        velocity = np.zeros(4)
        velocity[:2] = self.path.tangent(self.s) * self.speed
        velocity[3] = yaw_rate
        z = self.hold[2] - self.descent * (ctx.sense.t - self.t0)
        if z > self.depth_z:
            velocity[2] = -self.descent
        else:
            z = self.depth_z
        return Command(pose=np.array([xy[0], xy[1], z, self.yaw0 + offset]),
                       velocity=velocity)


class YawHunt(Behaviour):
    """Yaw hunting (thesis 4.4.1): clockwise one pitch, counter-clockwise two, repeated.

    z: the attractor ramps down at descent_speed_m_s to depth_z (a light press on a soft
    spring); x-y: a small spiral around centre_xy. yaw: from the entry yaw (or the one stored
    in memory['hunt'] on a resume), moves of pitch_rad clockwise (negative) then 2 pitch_rad
    counter-clockwise at rate_rad_s, repeated; past ccw_limit_rad of net counter-clockwise
    travel the pattern starts again from the entry yaw (the flange's limit). memory['hunt']
    keeps the pattern's place (a recovery resumes it); memory['hunts'] counts the cycles;
    `clockwise` is true while the current move is clockwise. status 'exhausted' after
    max_cycles cycles.
    """

    STATUSES = ('exhausted',)

    def __init__(self, *, centre_xy, depth_z, pitch_rad: float, rate_rad_s: float,
                 ccw_limit_rad: float, spiral_radius_m: float, spiral_pitch_m: float,
                 spiral_speed_m_s: float, descent_speed_m_s: float,
                 max_cycles: int = 1000) -> None:
        super().__init__()
        self.centre_xy = centre_xy
        self.depth_z = depth_z
        self.pitch = float(pitch_rad)
        self.rate = float(rate_rad_s)
        self.ccw_limit = float(ccw_limit_rad)
        self.spiral = SpiralPath(spiral_pitch_m, spiral_radius_m)
        self.spiral_length = math.pi * spiral_radius_m ** 2 / spiral_pitch_m
        self.spiral_speed = float(spiral_speed_m_s)
        self.descent = float(descent_speed_m_s)
        self.max_cycles = int(max_cycles)
        self.clockwise = True
        self.last_t = None

    def start(self, ctx: Context) -> None:
        """Start (or resume) the pattern from the stored place."""
        super().start(ctx)
        hunt = ctx.memory.get('hunt')
        if hunt is None:
            hunt = ctx.memory['hunt'] = {'yaw0': float(ctx.sense.pose[3]), 'travel': 0.0,
                                         's': 0.0}
        ctx.memory.setdefault('hunts', 0)
        self.last_t = ctx.sense.t

    def tick(self, ctx: Context) -> Command:
        """Advance the yaw pattern, the spiral and the descent."""
        hunt = ctx.memory['hunt']
        dt = max(0.0, ctx.sense.t - self.last_t)
        self.last_t = ctx.sense.t
        hunt['travel'] += self.rate * dt             # yaw travelled in the pattern (rad)
        cycle = 3 * self.pitch
        cycles, along = divmod(hunt['travel'], cycle)
        if along < self.pitch:                       # clockwise one pitch
            offset, self.clockwise = cycles * self.pitch - along, True
        else:                                        # counter-clockwise two
            offset, self.clockwise = cycles * self.pitch - self.pitch + (along - self.pitch), \
                False
        if cycles > ctx.memory['hunts']:
            ctx.memory['hunts'] = int(cycles)
        if offset > self.ccw_limit:                  # the flange's limit: from the top again
            hunt['travel'] = 0.0
            offset = 0.0
        if cycles >= self.max_cycles:
            self.status = 'exhausted'
        hunt['s'] = (hunt['s'] + self.spiral_speed * dt) % self.spiral_length
        xy = np.asarray(self.centre_xy, float) + self.spiral.point(hunt['s'])
        z = self.hold[2] - self.descent * (ctx.sense.t - self.t0)
        velocity = np.zeros(4)
        velocity[:2] = self.spiral.tangent(hunt['s']) * self.spiral_speed
        velocity[3] = -self.rate if self.clockwise else self.rate
        if z > self.depth_z:
            velocity[2] = -self.descent
        else:
            z = self.depth_z
        return Command(pose=np.array([xy[0], xy[1], z, hunt['yaw0'] + offset]),
                       velocity=velocity)


class ScrewIn(Behaviour):
    """Rotation coordinated with descent (thesis 4.4.1): yaw and z attractors move together.

    The attractor turns clockwise at rate_rad_s and goes down at speed_m_s, from the robot's
    pose on entry, to depth_z at most; the springs let the robot comply with the mesh.
    """

    STATUSES = ()

    def __init__(self, *, rate_rad_s: float, speed_m_s: float, depth_z) -> None:
        super().__init__()
        self.rate = float(rate_rad_s)
        self.speed = float(speed_m_s)
        self.depth_z = depth_z

    def tick(self, ctx: Context) -> Command:
        """Turn and go down together."""
        dt = ctx.sense.t - self.t0
        pose = self.hold.copy()
        velocity = np.zeros(4)
        pose[3] -= self.rate * dt
        velocity[3] = -self.rate
        pose[2] -= self.speed * dt
        if pose[2] > self.depth_z:
            velocity[2] = -self.speed
        else:
            pose[2] = self.depth_z
        return Command(pose=pose, velocity=velocity)


class YawSweptSearch(PathSearch):
    """A path search whose yaw sweeps a triangle wave around a yaw (thesis 5.6).

    The rotational search of the keyed peg: yaw_for(ctx) +- amplitude_rad at rate_rad_s.
    """

    def __init__(self, path_for, *, yaw_for, amplitude_rad: float, rate_rad_s: float,
                 **kwargs) -> None:
        super().__init__(path_for, **kwargs)
        self.yaw_for = yaw_for
        self.amplitude = float(amplitude_rad)
        self.rate = float(rate_rad_s)

    def tick(self, ctx: Context) -> Command:
        """Return the path search's command, its yaw swept."""
        command = super().tick(ctx)
        offset, sign = triangle(self.rate * (ctx.sense.t - self.t0), self.amplitude)
        command.pose[3] = float(self.yaw_for(ctx)) + offset
        if self.status is None:
            command.velocity[3] = sign * self.rate
        return command


class Turn(Behaviour):
    """Turn the yaw attractor to target(ctx) at rate_rad_s, x-y held, z at z_for(ctx).

    status 'arrived' settle_s after the attractor reached the target, with the robot's yaw
    within tolerance_rad of it; 'blocked' when the sensed z moment stays above
    moment_limit_nm for stop_s (the key against a slot's side), or when the yaw stays off
    the target stall_s past the settling with no such moment (a joint at its limit: the
    sensor above the tool does not feel it). Then memory['stop_yaw'] is the robot's yaw at
    the stop and the attractor stays there.
    """

    STATUSES = ('arrived', 'blocked')

    def __init__(self, target, *, rate_rad_s: float, z_for=None, moment_limit_nm: float,
                 stop_s: float, settle_s: float = 0.2, tolerance_rad: float = 0.1,
                 stall_s: float = 1.0) -> None:
        super().__init__()
        self.target = target
        self.rate = float(rate_rad_s)
        self.z_for = z_for
        self.moment_limit = float(moment_limit_nm)
        self.stop_s = float(stop_s)
        self.settle_s = float(settle_s)
        self.tolerance = float(tolerance_rad)
        self.stall_s = float(stall_s)
        self.goal = 0.0
        self.high_since = None
        self.reached_at = None
        self.stopped = None

    def start(self, ctx: Context) -> None:
        """From the robot's pose, toward the target yaw."""
        super().start(ctx)
        self.goal = float(self.target(ctx))
        self.high_since = self.reached_at = self.stopped = None
        if self.z_for is not None:
            self.hold[2] = float(self.z_for(ctx))

    def tick(self, ctx: Context) -> Command:
        """Yaw attractor ramping to the goal; watch the moment."""
        pose = self.hold.copy()
        velocity = np.zeros(4)
        if self.stopped is not None:
            pose[3] = self.stopped
            return Command(pose=pose)
        delta = self.goal - self.hold[3]
        turned = self.rate * (ctx.sense.t - self.t0)
        if turned >= abs(delta):
            pose[3] = self.goal
            self.reached_at = ctx.sense.t if self.reached_at is None else self.reached_at
            settled = ctx.sense.t - self.reached_at - self.settle_s
            if settled >= 0.0 and abs(float(ctx.sense.pose[3]) - self.goal) <= self.tolerance:
                self.status = 'arrived'
            elif settled >= self.stall_s:
                return self._stop(ctx, pose)
        else:
            pose[3] = self.hold[3] + math.copysign(turned, delta)
            velocity[3] = math.copysign(self.rate, delta)
        if abs(ctx.sense.wrench[3]) > self.moment_limit:
            self.high_since = ctx.sense.t if self.high_since is None else self.high_since
            if ctx.sense.t - self.high_since >= self.stop_s:
                return self._stop(ctx, pose)
        else:
            self.high_since = None
        return Command(pose=pose, velocity=velocity)

    def _stop(self, ctx: Context, pose: np.ndarray) -> Command:
        """Blocked: hold the yaw where the robot is."""
        self.stopped = float(ctx.sense.pose[3])
        ctx.memory['stop_yaw'] = self.stopped
        self.status = 'blocked'
        pose[3] = self.stopped
        return Command(pose=pose)
