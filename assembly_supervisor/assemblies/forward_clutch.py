"""The forward-clutch automaton (thesis 4.3): a blind 3-D search under soft springs.

APPROACH (over the housing axis, clear of the first ring) -> SEARCH -> RELEASE -> DONE, and
FAILED. SEARCH is one state, as the thesis' strategy has no switching law: the z attractor
stands well below the rings so that a soft virtual spring presses, and the x-y attractor
spirals (pitch no wider than the 0.23 mm tolerance) while the yaw oscillates, the pattern
repeated as long as it takes (adept_sim's rings float, so the robot deviates from the
attractor and one pass is not exhaustive). The depth is watched every tick: each ring the
hub's bottom passes is noted with its time; past the last ring's bottom the part is released
and the robot departs. A search that exceeds search_timeout_s, or a flange torque above the
jam limit for jam_time_s, ends in FAILED with the reason and the rings passed.

Strategies: `basic`, and `improved` (thesis 4.3.3): a higher flange torque limit and yaw
stiffness to beat the ring friction that grows with depth, the yaw turned to the flange's
limit before reversing (fewer reversals), and a smaller search radius from a better-known hub
centre.
"""

from dataclasses import dataclass, fields
import math

from adept_common.params import param, ParamError
from adept_sim.fixtures.forward_clutch import RING_PITCH_M, RING_THICKNESS_M
from assembly_supervisor.automaton import Automaton, on_status, State, Transition
from assembly_supervisor.behaviours import Approach, ReleaseAndDepart, SpiralYawSearch
from assembly_supervisor.spec import AssemblyParams, AssemblySpec, settings_with

STRATEGIES = ('basic', 'improved')
J3_INERTIA_KG = 18.0        # the identified z inertia: the soft spring's damping ratio on it


@dataclass(frozen=True)
class ClutchParams(AssemblyParams):
    """The clutch strategy's settings (SI units); `improved_*` apply to the improved one."""

    rcc: str = param('compliant', 'the RCC below the sensor while the assembly runs',
                     choices=('compliant', 'locked'))
    strategy: str = param('improved', 'basic, or improved (thesis 4.3.3)', choices=STRATEGIES)
    approach_clearance_m: float = param(0.003, 'approach height above the first ring',
                                        low=0.001, high=0.05)
    descent_speed_m_s: float = param(0.02, 'the z attractor goes down at this speed to its '
                                     'depth', low=0.001, high=0.5)
    approach_speed_m_s: float = param(0.05, 'approach speed', low=0.001, high=0.5)
    press_depth_m: float = param(0.05, 'z attractor below the first ring top (the soft '
                                 'spring presses)', low=0.005, high=0.1)
    z_stiffness_n_per_m: float = param(600.0, 'soft z spring (K_vir z)', low=50.0, high=5000.0)
    xy_stiffness_n_per_m: float = param(2000.0, 'x-y springs under nac and nac_original',
                                        low=100.0, high=50000.0)
    ifc_xy_stiffness_n_per_m: float = param(15000.0, 'x-y springs under ifc: no inner servo '
                                            "masks the joints' stiction, so they must be "
                                            'stiffer to follow a millimetre spiral',
                                            low=100.0, high=50000.0)
    spiral_pitch_m: float = param(0.0002, 'x-y spiral pitch (<= the 0.23 mm tolerance)',
                                  low=1e-5, high=0.001)
    spiral_speed_m_s: float = param(0.006, 'attractor speed along the spiral', low=1e-4,
                                    high=0.05)
    search_radius_m: float = param(0.0025, 'basic: spiral radius around the housing axis '
                                   "(ring eccentricity and the hub's place in the gripper)",
                                   low=1e-4, high=0.01)
    yaw_amplitude_rad: float = param(0.3, 'basic: yaw oscillation amplitude', low=0.01,
                                     high=4.5)
    yaw_rate_rad_s: float = param(1.5, 'basic: yaw oscillation rate', low=0.01, high=10.0)
    yaw_stiffness_nm_per_rad: float = param(4.0, 'basic: K_vir yaw', low=0.1, high=100.0)
    flange_torque_limit_nm: float = param(1.5, 'basic: largest flange torque the controller '
                                          'commands (its max_wrench yaw)', low=0.1, high=10.0)
    improved_search_radius_m: float = param(0.0018, 'improved: spiral radius (the ring '
                                            "eccentricity and the tolerance: the hub's centre "
                                            'is known)', low=1e-4, high=0.01)
    improved_yaw_amplitude_rad: float = param(1.0, 'improved: yaw amplitude (the flange '
                                              'turned far before reversing)', low=0.01,
                                              high=4.5)
    improved_yaw_rate_rad_s: float = param(4.0, 'improved: yaw rate (kept up against the '
                                           'ring friction)', low=0.01, high=10.0)
    improved_yaw_stiffness_nm_per_rad: float = param(15.0, 'improved: K_vir yaw', low=0.1,
                                                     high=100.0)
    improved_locked_yaw_reversal_accel_rad_s2: float = param(
        40.0, 'improved, RCC locked: the yaw wave slows into each end and speeds up again at '
        'this (0: it reverses at once, as with the RCC compliant; with nothing to yield, a '
        "reversal at once slams the hub's teeth into the engaged rings and trips the "
        'break-away)', low=0.0, high=1000.0)
    improved_flange_torque_limit_nm: float = param(4.0, 'improved: flange torque limit',
                                                   low=0.1, high=10.0)
    insert_margin_m: float = param(0.0005, 'done when the hub bottom is this far below the '
                                   'last ring', low=0.0, high=0.005)
    jam_torque_nm: float = param(4.2, 'a sensed flange torque above this ...', low=0.1,
                                 high=20.0)
    jam_time_s: float = param(1.0, '... for this long is a jam (failed)', low=0.01,
                              high=60.0)
    search_timeout_s: float = param(60.0, 'the search gives up after this', low=1.0,
                                    high=3600.0)
    settle_s: float = param(0.2, 'after opening the gripper, wait this long', low=0.0,
                            high=5.0)
    depart_height_m: float = param(0.04, 'then rise this far', low=0.005, high=0.2)
    depart_speed_m_s: float = param(0.05, '... at this speed', low=0.001, high=0.5)

    @classmethod
    def label(cls) -> str:
        """How errors name this set."""
        return 'forward-clutch'

    def validate(self) -> None:
        """Every number finite (ranges are checked per field)."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ParamError(f'{f.name} must be finite, got {value!r}')

    def pick(self, name: str) -> float:
        """Return the strategy's value of a setting that the improved strategy changes."""
        return getattr(self, f'improved_{name}' if self.strategy == 'improved' else name)

    @property
    def yaw_reversal_accel_rad_s2(self) -> float:
        """The yaw wave's turning acceleration (0: a triangle, reversing at once)."""
        if self.strategy == 'improved' and self.rcc == 'locked':
            return self.improved_locked_yaw_reversal_accel_rad_s2
        return 0.0


@dataclass(frozen=True)
class ClutchKnowledge:
    """What the controller knows of the clutch: the housing axis, the ring stack's heights."""

    housing_xy: tuple
    top_z: float
    rings: int
    ring_pitch_m: float = RING_PITCH_M
    ring_thickness_m: float = RING_THICKNESS_M

    @classmethod
    def from_task(cls, task) -> 'ClutchKnowledge':
        """From a ClutchTask: its nominal geometry only (not the rings' offsets or turns)."""
        return cls(housing_xy=tuple(task.housing_xy), top_z=task.top_z, rings=task.rings)

    def ring_bottom_z(self, ring: int) -> float:
        """Height of ring `ring`'s bottom face (1 = top)."""
        return self.top_z - (ring - 1) * self.ring_pitch_m - self.ring_thickness_m


def clutch_automaton(knowledge: ClutchKnowledge, params: ClutchParams) -> Automaton:
    """Build the automaton for a clutch of knowledge.rings rings."""
    p = params
    done_z = knowledge.ring_bottom_z(knowledge.rings) - p.insert_margin_m

    def progress(ctx):
        memory = ctx.memory
        z = ctx.z
        passed = memory['rings_passed']
        while passed < knowledge.rings and z < knowledge.ring_bottom_z(passed + 1):
            passed += 1
            memory['ring_times'][str(passed)] = round(ctx.sense.t - memory['search_t0'], 3)
        memory['rings_passed'] = passed
        memory['depth_m'] = max(memory['depth_m'], knowledge.top_z - z)
        fz, mz = ctx.fz, float(ctx.sense.wrench[3])
        memory['peak_fz_n'] = max(memory['peak_fz_n'], fz)
        memory['peak_mz_nm'] = max(memory['peak_mz_nm'], abs(mz))
        memory['fz_sum'] += fz
        memory['ticks'] += 1
        if abs(mz) > p.jam_torque_nm:
            memory.setdefault('jam_since', ctx.sense.t)
        else:
            memory.pop('jam_since', None)

    search = SpiralYawSearch(centre_xy=knowledge.housing_xy,
                             depth_z=knowledge.top_z - p.press_depth_m,
                             radius_m=p.pick('search_radius_m'), pitch_m=p.spiral_pitch_m,
                             speed_m_s=p.spiral_speed_m_s,
                             amplitude_rad=p.pick('yaw_amplitude_rad'),
                             rate_rad_s=p.pick('yaw_rate_rad_s'),
                             descent_speed_m_s=p.descent_speed_m_s,
                             reversal_accel_rad_s2=p.yaw_reversal_accel_rad_s2,
                             progress=progress)

    def start(ctx):
        ctx.memory.update(rings_passed=0, ring_times={}, depth_m=0.0, peak_fz_n=0.0,
                          peak_mz_nm=0.0, fz_sum=0.0, ticks=0, search_cycles=0, reason='',
                          search_t0=ctx.sense.t, insertion_s=None)

    def begin_search(ctx):
        ctx.memory['search_t0'] = ctx.sense.t

    def inserted(ctx):
        return ctx.z < done_z

    def on_inserted(ctx):
        progress(ctx)                       # the last ring is passed on this very tick
        ctx.memory['insertion_s'] = round(ctx.sense.t - ctx.memory['search_t0'], 3)

    def jammed(ctx):
        since = ctx.memory.get('jam_since')
        return since is not None and ctx.sense.t - since >= p.jam_time_s

    def timed_out(ctx):
        return ctx.t_in_state > p.search_timeout_s

    def fail(reason):
        def action(ctx):
            ctx.memory['reason'] = reason(ctx)
        return action

    def rings(ctx):
        return f"{ctx.memory['rings_passed']} of {knowledge.rings} rings passed"

    def values(ctx):
        return {'rings_passed': ctx.memory['rings_passed'],
                'depth': knowledge.top_z - ctx.z, 'mz': float(ctx.sense.wrench[3])}

    above = (*knowledge.housing_xy, knowledge.top_z + p.approach_clearance_m)
    states = [
        State('APPROACH', Approach(lambda ctx: (*above, ctx.sense.pose[3]),
                                   speed_m_s=p.approach_speed_m_s),
              on_enter=start, timeout_s=30.0,
              transitions=[on_status('arrived', ('SEARCH',))]),
        State('SEARCH', search, on_enter=begin_search, transitions=[
            Transition('inserted', inserted, ('RELEASE',), action=on_inserted, values=values),
            Transition('jammed', jammed, ('FAILED',), values=values,
                       action=fail(lambda ctx: f'jammed: flange torque above '
                                               f'{p.jam_torque_nm:g} N m for '
                                               f'{p.jam_time_s:g} s, {rings(ctx)}')),
            Transition('search timeout', timed_out, ('FAILED',), values=values,
                       action=fail(lambda ctx: f'timeout: {p.search_timeout_s:g} s, '
                                               f'{rings(ctx)}'))]),
        State('RELEASE', ReleaseAndDepart(height_m=p.depart_height_m,
                                          speed_m_s=p.depart_speed_m_s, settle_s=p.settle_s),
              timeout_s=10.0, transitions=[on_status('arrived', ('DONE',))]),
        State('DONE', outcome='assembled'),
        State('FAILED', outcome='failed')]
    return Automaton('forward_clutch', states, 'APPROACH', ('assembled', 'failed'))


def clutch_figures(automaton: Automaton) -> dict:
    """Return the insertion time, rings passed and when, depth, z force, torque, cycles."""
    memory = automaton.memory
    ticks = memory.get('ticks', 0)
    return {'insertion_time_s': memory.get('insertion_s'),
            'rings_passed': memory.get('rings_passed', 0),
            'ring_passed_at_s': memory.get('ring_times', {}),
            'depth_mm': round(memory.get('depth_m', 0.0) * 1e3, 2),
            'peak_fz_n': round(memory.get('peak_fz_n', 0.0), 2),
            'mean_fz_n': round(memory.get('fz_sum', 0.0) / ticks, 2) if ticks else None,
            'peak_mz_nm': round(memory.get('peak_mz_nm', 0.0), 3),
            'search_cycles': memory.get('search_cycles', 0)}


def build(task, params: ClutchParams) -> Automaton:
    """Build the automaton of a ClutchTask."""
    return clutch_automaton(ClutchKnowledge.from_task(task), params)


def controller_settings(params: ClutchParams) -> dict:
    """Return the clutch's gains: the soft z spring, the strategy's yaw spring and limit."""
    k_z = params.z_stiffness_n_per_m
    k_yaw = params.pick('yaw_stiffness_nm_per_rad')
    k_xy = params.ifc_xy_stiffness_n_per_m if params.controller == 'ifc' \
        else params.xy_stiffness_n_per_m
    b_xy = 150.0 * math.sqrt(k_xy / 2000.0)       # the default's ratio on the same inertia
    settings = settings_with(
        k_vir=[k_xy, k_xy, k_z, k_yaw],
        b_vir=[b_xy, b_xy, 2 * 0.8 * math.sqrt(k_z * J3_INERTIA_KG), 0.08 * k_yaw],
        max_distance=[0.05, 0.05, max(0.05, params.press_depth_m + 0.01), 4.5],
        max_wrench=[100.0, 100.0, 150.0, params.pick('flange_torque_limit_nm')])
    return settings


ASSEMBLY = AssemblySpec(name='forward_clutch', params=ClutchParams, build=build,
                        figures=clutch_figures, controller_settings=controller_settings,
                        table_time='insertion_time_s',
                        description='forward clutch (thesis 4.3)')
