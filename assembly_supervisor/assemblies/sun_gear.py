"""The sun-gear automaton (thesis 4.4): yaw hunting, then a rotation coordinated with descent.

APPROACH (over the carrier axis, clear of the planets) -> HUNT -> INSERT -> RELEASE -> DONE;
JAMMED and FAILED end it otherwise. HUNT (with the confining ring; strategy `hunting`): a
light press from a soft z spring, a small x-y spiral, and the yaw hunting clockwise one sun
tooth pitch, then counter-clockwise two, repeated within the flange's counter-clockwise
limit; a descent during a clockwise move ends the hunt (the teeth have met the gaps). Without
the ring the `trivial` strategy: the same press and a slow clockwise turn, no hunting.
INSERT: a clockwise rotation coordinated with descent, both through the attractor, so the
springs let the sun comply with the mesh; past insert_depth_m the part is released.

Jams: a sensed flange torque above flange_torque_limit_nm (the explicit limit of the thesis'
Fig. 4.5: the wind-up that was stopped as dangerous), or no new depth for no_progress_s,
ends in JAMMED with the reason; the robot then holds where it is, with its attractor on its
own pose, so the torque is released. With `jam_recovery` (beyond the thesis): a torque above
recovery_torque_nm with no descent for recovery_time_s backs off (the yaw attractor put back
on the robot's yaw, the wind-up released), lifts lift_m, and resumes the hunt where it was.
"""

from dataclasses import dataclass
import math

from adept_common.params import param
from adept_sim.fixtures.sun_gear import SUN_PITCH_RAD
from assembly_supervisor.automaton import Automaton, Behaviour, Command, State, Transition
from assembly_supervisor.behaviours import Approach, ReleaseAndDepart, ScrewIn, YawHunt
from assembly_supervisor.spec import AssemblyParams, AssemblySpec, settings_with

STRATEGIES = ('auto', 'hunting', 'trivial')
OUTCOMES = ('assembled', 'jammed', 'failed')
J3_INERTIA_KG = 18.0
# The peak z force after the first contact's transient (the landing) is what Fig. 4.5 and 4.6
# compare: it leaves out the first LANDING_S of contact.
LANDING_S = 0.2


@dataclass(frozen=True)
class SunGearParams(AssemblyParams):
    """The sun gear's strategy settings (SI units)."""

    rcc: str = param('compliant', 'the RCC below the sensor while the assembly runs',
                     choices=('compliant', 'locked'))
    strategy: str = param('auto', 'auto: hunting with the confining ring, trivial without it',
                          choices=STRATEGIES)
    jam_recovery: bool = param(False, 'detect a jam (torque rising, no progress) and recover: '
                               'back off, lift, resume the hunt')
    approach_clearance_m: float = param(0.003, 'approach height above the planets', low=0.001,
                                        high=0.05)
    approach_speed_m_s: float = param(0.05, 'approach speed', low=0.001, high=0.5)
    press_depth_m: float = param(0.03, "z attractor below the planets' top (the soft spring "
                                 'presses lightly)', low=0.002, high=0.1)
    z_stiffness_n_per_m: float = param(600.0, 'soft z spring (K_vir z) under nac', low=50.0,
                                       high=5000.0)
    ifc_z_stiffness_n_per_m: float = param(4000.0, 'z spring under ifc: stiffer, so that the '
                                           'press overcomes the nut friction it does not mask',
                                           low=50.0, high=10000.0)
    descent_speed_m_s: float = param(0.02, 'the z attractor goes down at this speed',
                                     low=0.001, high=0.5)
    xy_stiffness_n_per_m: float = param(2000.0, 'x-y springs under nac and nac_original',
                                        low=100.0, high=50000.0)
    ifc_xy_stiffness_n_per_m: float = param(15000.0, 'x-y springs under ifc (no inner servo '
                                            "masks the joints' stiction)", low=100.0,
                                            high=50000.0)
    yaw_stiffness_nm_per_rad: float = param(5.0, 'K_vir yaw under nac', low=0.1, high=100.0)
    ifc_yaw_stiffness_nm_per_rad: float = param(5.0, "K_vir yaw under ifc (the flange's "
                                                'stiction is not masked)', low=0.1,
                                                high=100.0)
    spiral_radius_m: float = param(0.0012, 'the small x-y search: spiral radius (the '
                                   "carrier's uncertain place)", low=1e-5, high=0.005)
    spiral_pitch_m: float = param(0.0001, 'spiral pitch', low=1e-5, high=0.001)
    spiral_speed_m_s: float = param(0.004, 'speed along the spiral', low=1e-5, high=0.05)
    hunt_rate_rad_s: float = param(0.2, 'yaw rate of the hunting moves', low=0.01, high=5.0)
    ccw_limit_rad: float = param(2.5, "the flange's counter-clockwise travel before the "
                                 'pattern starts again', low=0.1, high=4.5)
    engage_drop_m: float = param(0.002, "a descent this far below the hunt's contact height "
                                 'during a clockwise move ends the hunt', low=1e-4, high=0.01)
    trivial_rate_rad_s: float = param(0.3, 'trivial: clockwise turn rate', low=0.01, high=5.0)
    insert_rate_rad_s: float = param(0.05, 'insertion: clockwise rate with the descent',
                                     low=0.0, high=5.0)
    insert_speed_m_s: float = param(0.01, 'insertion: descent speed of the attractor',
                                    low=1e-4, high=0.1)
    insert_depth_m: float = param(0.008, "done past this depth below the planets' top",
                                  low=0.001, high=0.013)
    flange_torque_limit_nm: float = param(1.0, 'a sensed flange torque above this ends the '
                                          'run as jammed (the thesis stopped such a run)',
                                          low=0.1, high=10.0)
    controller_torque_limit_nm: float = param(4.0, "the controller's own clamp of the virtual "
                                              'torque (max_wrench yaw): above the flange limit '
                                              'so that it does not mask a wind-up',
                                              low=0.1, high=20.0)
    no_progress_s: float = param(30.0, 'no new depth for this long is a jam', low=1.0,
                                 high=600.0)
    recovery_torque_nm: float = param(0.6, 'jam_recovery: a torque above this ...', low=0.05,
                                      high=10.0)
    recovery_time_s: float = param(0.3, '... with no descent for this long triggers a '
                                   'recovery', low=0.01, high=10.0)
    lift_m: float = param(0.002, 'jam_recovery: lift this far', low=0.0, high=0.02)
    search_timeout_s: float = param(60.0, 'the assembly fails after this much searching',
                                    low=1.0, high=3600.0)
    settle_s: float = param(0.2, 'after opening the gripper, wait this long', low=0.0,
                            high=5.0)
    depart_height_m: float = param(0.04, 'then rise this far', low=0.005, high=0.2)
    depart_speed_m_s: float = param(0.05, '... at this speed', low=0.001, high=0.5)

    @classmethod
    def label(cls) -> str:
        """How errors name this set."""
        return 'sun-gear'

    def validate(self) -> None:
        """Return the controller's clamp must not mask the flange limit; the depths must fit."""
        from adept_common.params import ParamError
        if self.controller_torque_limit_nm <= self.flange_torque_limit_nm:
            raise ParamError('controller_torque_limit_nm must exceed flange_torque_limit_nm '
                             '(a clamp below the limit would hide the wind-up)')
        if self.insert_depth_m >= self.press_depth_m:
            raise ParamError('insert_depth_m must be above press_depth_m (the press reaches '
                             'past the depth that counts as done)')


@dataclass(frozen=True)
class SunGearKnowledge:
    """What the controller knows of the planetary set: the carrier axis, the heights, the ring."""

    carrier_xy: tuple
    top_z: float
    confining_ring: bool
    pitch_rad: float = SUN_PITCH_RAD

    @classmethod
    def from_task(cls, task) -> 'SunGearKnowledge':
        """From a SunGearTask: its nominal geometry only (not the planets' rotations)."""
        return cls(carrier_xy=tuple(task.carrier_xy), top_z=task.top_z,
                   confining_ring=task.confining_ring)


class Backoff(Behaviour):
    """Release the wind-up: attractor yaw on the robot's yaw, rise lift_m, hold hold_s."""

    STATUSES = ('done',)

    def __init__(self, *, lift_m: float, hold_s: float) -> None:
        super().__init__()
        self.lift = float(lift_m)
        self.hold_s = float(hold_s)

    def tick(self, ctx):
        """Hold the robot's own yaw, a little higher."""
        pose = self.hold.copy()
        pose[2] += self.lift
        if ctx.sense.t - self.t0 >= self.hold_s:
            self.status = 'done'
        return Command(pose=pose)


def sun_gear_automaton(knowledge: SunGearKnowledge, params: SunGearParams) -> Automaton:
    """Build the automaton (hunting or trivial, with or without jam recovery)."""
    p = params
    strategy = p.strategy if p.strategy != 'auto' else \
        ('hunting' if knowledge.confining_ring else 'trivial')
    depth_z = knowledge.top_z - p.press_depth_m
    done_z = knowledge.top_z - p.insert_depth_m

    def watch(ctx):
        memory = ctx.memory
        fz, mz = ctx.fz, float(ctx.sense.wrench[3])
        memory['peak_fz_n'] = max(memory['peak_fz_n'], fz)
        memory['peak_mz_nm'] = max(memory['peak_mz_nm'], abs(mz))
        memory['fz_sum'] += fz
        memory['ticks'] += 1
        depth = knowledge.top_z - ctx.z
        if depth > memory['depth_m'] + 1e-4:
            memory['depth_m'] = depth
            memory['progress_t'] = ctx.sense.t
        if fz > 3.0 and memory.get('contact_z') is None:
            memory['contact_z'] = ctx.z
            memory.setdefault('contact_t', ctx.sense.t)
        if memory.get('contact_t') is not None \
                and ctx.sense.t - memory['contact_t'] > LANDING_S:
            memory['peak_fz_after_landing_n'] = max(
                memory.get('peak_fz_after_landing_n', 0.0), fz)
        if abs(mz) > p.recovery_torque_nm:
            memory.setdefault('torque_since', ctx.sense.t)
        else:
            memory.pop('torque_since', None)

    class Watched(Behaviour):
        """A behaviour with the assembly's bookkeeping run first every tick."""

        def __init__(self, inner):
            super().__init__()
            self.inner = inner
            self.STATUSES = inner.STATUSES

        @property
        def status(self):
            return self.inner.status

        @status.setter
        def status(self, value):
            if value is not None:
                self.inner.status = value

        @property
        def clockwise(self):
            return getattr(self.inner, 'clockwise', True)

        def start(self, ctx):
            self.inner.start(ctx)
            self.hold, self.t0 = self.inner.hold, self.inner.t0

        def tick(self, ctx):
            watch(ctx)
            return self.inner.tick(ctx)

    centre = knowledge.carrier_xy
    if strategy == 'hunting':
        search = YawHunt(centre_xy=centre, depth_z=depth_z, pitch_rad=knowledge.pitch_rad,
                         rate_rad_s=p.hunt_rate_rad_s, ccw_limit_rad=p.ccw_limit_rad,
                         spiral_radius_m=p.spiral_radius_m, spiral_pitch_m=p.spiral_pitch_m,
                         spiral_speed_m_s=p.spiral_speed_m_s,
                         descent_speed_m_s=p.descent_speed_m_s)
    else:
        search = ScrewIn(rate_rad_s=p.trivial_rate_rad_s, speed_m_s=p.descent_speed_m_s,
                         depth_z=depth_z)
    search = Watched(search)

    def start(ctx):
        ctx.memory.update(peak_fz_n=0.0, peak_mz_nm=0.0, fz_sum=0.0, ticks=0, depth_m=0.0,
                          progress_t=ctx.sense.t, search_t0=None, contact_z=None,
                          hunts=0, jams=0, recoveries=0, reason='', insertion_s=None,
                          hunt=None)

    def begin_search(ctx):
        ctx.memory['progress_t'] = ctx.sense.t
        if ctx.memory['search_t0'] is None:               # not on a resume after a recovery
            ctx.memory['search_t0'] = ctx.sense.t

    def engaged(ctx):
        contact = ctx.memory.get('contact_z')
        if contact is None or ctx.z > contact - p.engage_drop_m:
            return False
        return strategy == 'trivial' or ctx.behaviour.clockwise

    def inserted(ctx):
        return ctx.z < done_z

    def on_inserted(ctx):
        watch(ctx)
        ctx.memory['insertion_s'] = round(ctx.sense.t - ctx.memory['search_t0'], 3)

    def over_limit(ctx):
        return abs(float(ctx.sense.wrench[3])) > p.flange_torque_limit_nm

    def stalled(ctx):
        return ctx.sense.t - ctx.memory['progress_t'] > p.no_progress_s

    def winding(ctx):
        since = ctx.memory.get('torque_since')
        return p.jam_recovery and since is not None \
            and ctx.sense.t - since > p.recovery_time_s \
            and ctx.sense.t - ctx.memory['progress_t'] > p.recovery_time_s

    def jam(reason):
        def action(ctx):
            ctx.memory['jams'] += 1
            ctx.memory['reason'] = reason(ctx)
        return action

    def on_recover(ctx):
        ctx.memory['jams'] += 1
        ctx.memory['recoveries'] += 1
        ctx.memory.pop('torque_since', None)
        ctx.memory['contact_z'] = None

    def timed_out(ctx):
        t0 = ctx.memory['search_t0']
        return t0 is not None and ctx.sense.t - t0 > p.search_timeout_s

    def figures_values(ctx):
        return {'depth': knowledge.top_z - ctx.z, 'mz': float(ctx.sense.wrench[3]),
                'hunts': ctx.memory.get('hunts', 0)}

    torque_jam = Transition('torque limit', over_limit, ('JAMMED',), values=figures_values,
                            action=jam(lambda ctx: f'jammed: flange torque '
                                                   f'{abs(float(ctx.sense.wrench[3])):.2f} N m '
                                                   f'above the {p.flange_torque_limit_nm:g} N m'
                                                   f' limit'))
    stall = Transition('no progress', stalled, ('JAMMED',), values=figures_values,
                       action=jam(lambda ctx: f'jammed: no progress for '
                                              f'{p.no_progress_s:g} s'))
    timeout = Transition('search timeout', timed_out, ('FAILED',), values=figures_values,
                         action=lambda ctx: ctx.memory.update(
                             reason=f'timeout: {p.search_timeout_s:g} s of searching'))
    above = (*centre, knowledge.top_z + p.approach_clearance_m)
    states = [
        State('APPROACH', Approach(lambda ctx: (*above, ctx.sense.pose[3]),
                                   speed_m_s=p.approach_speed_m_s), on_enter=start,
              timeout_s=30.0, transitions=[Transition('arrived',
                                                      None, ('HUNT',), status='arrived')]),
        State('HUNT', search, on_enter=begin_search, transitions=[
            Transition('inserted', inserted, ('RELEASE',), action=on_inserted,
                       values=figures_values),
            Transition('engaged', engaged, ('INSERT',), values=figures_values),
            torque_jam,
            Transition('winding up', winding, ('RECOVER',), action=on_recover,
                       values=figures_values),
            stall, timeout]),
        State('INSERT', Watched(ScrewIn(rate_rad_s=p.insert_rate_rad_s,
                                        speed_m_s=p.insert_speed_m_s, depth_z=depth_z)),
              transitions=[Transition('inserted', inserted, ('RELEASE',), action=on_inserted,
                                      values=figures_values),
                           torque_jam,
                           Transition('winding up', winding, ('RECOVER',), action=on_recover,
                                      values=figures_values),
                           stall, timeout]),
        State('RECOVER', Watched(Backoff(lift_m=p.lift_m, hold_s=0.3)), transitions=[
            Transition('backed off', None, ('HUNT',), status='done', values=figures_values),
            torque_jam, timeout]),
        State('RELEASE', ReleaseAndDepart(height_m=p.depart_height_m,
                                          speed_m_s=p.depart_speed_m_s, settle_s=p.settle_s),
              timeout_s=10.0, transitions=[Transition('arrived', None, ('DONE',),
                                                      status='arrived')]),
        State('DONE', outcome='assembled'),
        State('JAMMED', outcome='jammed'),
        State('FAILED', outcome='failed')]
    automaton = Automaton('sun_gear', states, 'APPROACH', OUTCOMES)
    automaton.memory['strategy'] = strategy
    return automaton


def sun_gear_figures(automaton: Automaton) -> dict:
    """Return the insertion time, z force and torque, hunts, jams, recoveries, depth."""
    memory = automaton.memory
    ticks = memory.get('ticks', 0)
    return {'insertion_time_s': memory.get('insertion_s'),
            'strategy_used': memory.get('strategy'),
            'depth_mm': round(memory.get('depth_m', 0.0) * 1e3, 2),
            'peak_fz_n': round(memory.get('peak_fz_n', 0.0), 2),
            'peak_fz_after_landing_n': round(memory.get('peak_fz_after_landing_n', 0.0), 2),
            'mean_fz_n': round(memory.get('fz_sum', 0.0) / ticks, 2) if ticks else None,
            'peak_mz_nm': round(memory.get('peak_mz_nm', 0.0), 3),
            'hunts': memory.get('hunts', 0), 'jams': memory.get('jams', 0),
            'recoveries': memory.get('recoveries', 0)}


def build(task, params: SunGearParams) -> Automaton:
    """Build the automaton of a SunGearTask."""
    return sun_gear_automaton(SunGearKnowledge.from_task(task), params)


def controller_settings(params: SunGearParams) -> dict:
    """Return the gains: a soft z spring, the yaw spring, a torque clamp above the limit."""
    ifc = params.controller == 'ifc'
    k_z = params.ifc_z_stiffness_n_per_m if ifc else params.z_stiffness_n_per_m
    k_xy = params.ifc_xy_stiffness_n_per_m if ifc else params.xy_stiffness_n_per_m
    b_xy = 150.0 * math.sqrt(k_xy / 2000.0)
    k_yaw = params.ifc_yaw_stiffness_nm_per_rad if ifc else params.yaw_stiffness_nm_per_rad
    return settings_with(
        k_vir=[k_xy, k_xy, k_z, k_yaw],
        b_vir=[b_xy, b_xy, 2 * 0.8 * math.sqrt(k_z * J3_INERTIA_KG), 0.08 * k_yaw],
        max_distance=[0.05, 0.05, max(0.05, params.press_depth_m + 0.01), 4.5],
        max_wrench=[100.0, 100.0, 150.0, params.controller_torque_limit_nm])


ASSEMBLY = AssemblySpec(name='sun_gear', params=SunGearParams, build=build,
                        figures=sun_gear_figures, controller_settings=controller_settings,
                        table_time='insertion_time_s',
                        description='sun gear into a planetary set (thesis 4.4)')
