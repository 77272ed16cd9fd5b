"""The hybrid-automaton engine and the peg-in-hole automaton, on synthetic force/position traces.

A kinematic stand-in for the plant produces the traces: the peg follows the attractor in x,
y (clamped inside a box, which pushes back like a wall), falls at a fixed speed when pressed
and unsupported, rests on the first layer whose hole it is not over, and senses the press as
Fz. Scripted glitches (a force drop-out) exercise the error recovery.
"""

import math

import numpy as np
import pytest

from adept_common.params import ParamError
from assembly_supervisor.assemblies.peg_in_hole import (peg_figures, peg_in_hole_automaton,
                                                        PegKnowledge, PegParams)
from assembly_supervisor.assembly import AssemblyRun
from assembly_supervisor.automaton import (Automaton, AutomatonError, Behaviour, Command,
                                           on_status, Sense, State, Transition)
from assembly_supervisor.behaviours import RectangularPath, SpiralPath

pytestmark = pytest.mark.unit

DT = 1e-3
THICKNESS = 0.011
IMPACT_S = 0.005            # landing: the sensed force overshoots the press this long
NOISE_N = 0.3               # sensed force noise (ft_sensor's default)


class KinematicPeg:
    """Peg over a stack of layers with holes; walls at +-wall from the centre."""

    def __init__(self, holes, *, clearance=0.003, top=0.2, wall=0.02, centre=(0.0, 0.0),
                 start=(0.05, 0.05, 0.25)) -> None:
        self.holes = [np.array(h, float) for h in holes]
        self.clearance = clearance
        self.tops = [top - i * THICKNESS for i in range(len(holes))]
        self.floor = self.tops[-1] - THICKNESS
        self.centre = np.array(centre, float)
        self.wall = wall
        self.xyz = np.array(start, float)
        self.wrench = np.zeros(4)
        self.dropouts = []       # (t_start, t_end[, level]): sensed force lost (or at level)
        self.landed_at = None                # an impact: the force overshoots the press
        self.noise = np.random.default_rng(0)   # the sensor's noise (0.3 N, as ft_sensor)

    def support(self) -> float:
        """Height the peg rests on from where it is."""
        for top, hole in zip(self.tops, self.holes):
            if self.xyz[2] >= top - 1e-9 and np.linalg.norm(self.xyz[:2] - hole) \
                    > self.clearance:
                return top
        return self.floor

    def step(self, t: float, command: Command) -> Sense:
        target = np.array(command.pose[:2], float)
        inside = self.xyz[2] < self.tops[0] + 1e-9
        lateral = np.zeros(2)
        if inside:                  # the layers above slide only as far as the walls
            clamped = np.clip(target, self.centre - self.wall, self.centre + self.wall)
            lateral = -2000.0 * (target - clamped)
            target = clamped
        self.xyz[:2] = target
        fz = 0.0
        if command.enabled and math.isfinite(command.force[2]):
            support = self.support()
            if self.xyz[2] > support + 1e-9:
                self.xyz[2] = max(support, self.xyz[2] - 0.05 * DT)
                self.landed_at = None
            else:
                self.xyz[2] = support
                if self.landed_at is None:
                    self.landed_at = t
                impact = 1.5 if t - self.landed_at < IMPACT_S else 1.0
                fz = -command.force[2] * impact
        elif command.enabled:
            self.xyz[2] = max(self.support(), command.pose[2])
        fz += NOISE_N * self.noise.standard_normal()
        for start, end, *level in self.dropouts:
            if start <= t < end:
                fz = level[0] if level else 0.0
        self.wrench = np.array([lateral[0], lateral[1], fz, 0.0])
        return Sense(t=t, pose=np.array([*self.xyz, 0.0]), wrench=self.wrench.copy())


def knowledge_for(peg: KinematicPeg, *, centre=None) -> PegKnowledge:
    return PegKnowledge(layers=len(peg.holes), first_hole=tuple(peg.holes[0]),
                        approach=tuple(peg.holes[0] + np.array([0.06, 0.0])),
                        layer1_top_z=peg.tops[0],
                        clearances=(peg.clearance,) * len(peg.holes), centre=centre)


def drive(peg: KinematicPeg, params: PegParams, *, seconds=400.0, centre=None,
          on_tick=None) -> tuple:
    automaton = peg_in_hole_automaton(knowledge_for(peg, centre=centre), params)
    run = AssemblyRun(automaton, task='peg_in_hole', seed=0, controller='test',
                      strategy=params.strategy, figures=peg_figures)
    sense = peg.step(0.0, Command(pose=np.array([*peg.xyz, 0.0])))
    run.start(sense)
    records = []
    t = 0.0
    while not run.finished and t < seconds:
        command, new = run.tick(sense)
        records.extend(new)
        if on_tick is not None:
            on_tick(run, t)
        t += DT
        sense = peg.step(t, command)
    return run, records


def tops_visited(records) -> list:
    names = [records[0].source.split('/')[0]] if records[0].source else []
    for record in records:
        top = record.target.split('/')[0]
        if not names or names[-1] != top:
            names.append(top)
    return names


FAST = dict(search_speed_m_s=0.02, search_spacing_m=0.004, boundary_speed_m_s=0.04,
            approach_speed_m_s=0.2, init_speed_m_s=0.05)


# --- declarations ----------------------------------------------------------------------
class Still(Behaviour):
    def tick(self, ctx):
        return Command(pose=np.zeros(4))


def always(ctx):
    return True


@pytest.mark.parametrize('states, initial, outcomes, message', [
    ([State('A', Still(), transitions=[Transition('go', always, ('B',))])], 'A', ('done',),
     "transition to unknown state 'B'"),
    ([State('A', Still(), transitions=[Transition('go', always, ('END',))]),
      State('B', Still(), transitions=[Transition('go', always, ('END',))]),
      State('END', outcome='done')], 'A', ('done',), 'unreachable states: B'),
    ([State('A', Still(), transitions=[Transition('go', always, ('END',))]),
      State('END', outcome='finished')], 'A', ('done',),
     "undeclared outcome 'finished'"),
    ([State('A', Still())], 'Z', ('done',), "initial state 'Z' is not declared"),
    ([State('A')], 'A', ('done',), "state 'A' has no behaviour"),
    ([State('A', Still(), substates=[State('a', Still())])], 'A', ('done',),
     "composite state 'A' cannot have a behaviour"),
    ([State('A', Still()), State('A', Still())], 'A', ('done',), "state 'A' declared twice"),
    ([State('A', Still(), transitions=[Transition('go', always, ())])], 'A', ('done',),
     'has no target'),
])
def test_declaration_errors_at_load_time(states, initial, outcomes, message):
    with pytest.raises(AutomatonError, match=message):
        Automaton('t', states, initial, outcomes)


def test_substates_and_outer_transitions_first():
    inner = State('inner', Still(), transitions=[Transition('in', always, ('other',))])
    other = State('other', Still())
    outer = State('P', substates=[inner, other],
                  transitions=[Transition('out', lambda ctx: ctx.sense.t > 0.5, ('END',))])
    a = Automaton('t', [outer, State('END', outcome='done')], 'P', ('done',))
    a.start(Sense(0.0, np.zeros(4), np.zeros(4)))
    assert a.state_name == 'P/inner'
    a.tick(Sense(0.1, np.zeros(4), np.zeros(4)))
    assert a.state_name == 'P/other'
    a.tick(Sense(0.6, np.zeros(4), np.zeros(4)))
    assert a.finished and a.outcome == 'done'
    assert [r.event for r in a.history] == ['start', 'in', 'out']


def test_state_timeout_and_abort():
    a = Automaton('t', [State('A', Still(), timeout_s=1.0,
                              transitions=[Transition('x', lambda ctx: False, ('END',))]),
                        State('END', outcome='done')], 'A', ('done', 'aborted', 'failed'))
    a.start(Sense(0.0, np.zeros(4), np.zeros(4)))
    a.tick(Sense(0.9, np.zeros(4), np.zeros(4)))
    assert not a.finished
    a.tick(Sense(1.1, np.zeros(4), np.zeros(4)))
    assert a.outcome == 'failed' and 'timeout: 1 s in A' in a.reason
    b = Automaton('t', [State('A', Still(), transitions=[
        Transition('x', lambda ctx: False, ('END',))]), State('END', outcome='done')], 'A',
        ('done', 'aborted'))
    b.start(Sense(0.0, np.zeros(4), np.zeros(4)))
    b.abort('user')
    command, _ = b.tick(Sense(0.1, np.ones(4), np.zeros(4)))
    assert b.outcome == 'aborted' and b.reason == 'user' and command.enabled


def test_params_validated():
    with pytest.raises(ParamError, match='unknown peg-in-hole parameter'):
        PegParams.create(serch_force_n=20.0)
    with pytest.raises(ParamError, match='strategy must be one of'):
        PegParams.create(strategy='magic')
    with pytest.raises(ParamError, match='search_force_n must be a positive'):
        PegParams.create(search_force_n=-1.0)
    with pytest.raises(ParamError, match='contact_force_n must not exceed'):
        PegParams.create(contact_force_n=40.0)
    with pytest.raises(ParamError, match='controller must be one of nac, nac_original, ifc'):
        PegParams.create(controller='pd')
    assert PegParams.create(search_force_n=25).search_force_n == 25.0     # an int is a number


class Arrives(Behaviour):
    STATUSES = ('arrived',)

    def tick(self, ctx):
        if ctx.sense.t >= 0.5:
            self.status = 'arrived'
        return Command(pose=np.zeros(4))


def test_status_transitions_are_declared_and_validated_at_load_time():
    message = "waits for status 'located', which its behaviour does not declare"
    with pytest.raises(AutomatonError, match=message):
        Automaton('t', [State('A', Arrives(), transitions=[on_status('located', ('END',))]),
                        State('END', outcome='done')], 'A', ('done',))
    with pytest.raises(AutomatonError, match='has neither a guard nor a status'):
        Automaton('t', [State('A', Arrives(), transitions=[Transition('x', None, ('END',))]),
                        State('END', outcome='done')], 'A', ('done',))
    a = Automaton('t', [State('A', Arrives(), transitions=[on_status('arrived', ('END',))]),
                        State('END', outcome='done')], 'A', ('done',))
    a.start(Sense(0.0, np.zeros(4), np.zeros(4)))
    a.tick(Sense(0.4, np.zeros(4), np.zeros(4)))
    assert not a.finished
    a.tick(Sense(0.5, np.zeros(4), np.zeros(4)))        # the behaviour finishes this tick
    a.tick(Sense(0.501, np.zeros(4), np.zeros(4)))
    assert a.outcome == 'done' and [r.event for r in a.history] == ['start', 'arrived']
    assert set(a.outcomes) == {'done', 'aborted', 'failed'}   # every automaton can end so


def test_an_undeclared_status_is_an_error():
    behaviour = Arrives()
    with pytest.raises(AutomatonError, match="Arrives has no status 'lost'"):
        behaviour.status = 'lost'


# --- search paths ----------------------------------------------------------------------
def test_rectangular_path_grows_by_the_spacing():
    path = RectangularPath(0.005, 0.012)
    corners = [path.point(s) for s in (0.005, 0.010, 0.020, 0.030, 0.045)]
    np.testing.assert_allclose(corners, [[0.005, 0], [0.005, 0.005], [-0.005, 0.005],
                                         [-0.005, -0.005], [0.010, -0.005]], atol=1e-12)
    assert not path.exhausted(0.045)
    assert path.exhausted(0.2)


def test_spiral_path_moves_at_constant_speed_and_pitch():
    path = SpiralPath(0.006, 0.03)
    points = np.array([path.point(s) for s in np.arange(0.0, 0.3, 0.001)])
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert np.allclose(steps[5:], 0.001, rtol=0.02)
    radius = np.linalg.norm(path.point(0.25))
    later = path.phi(0.25) + 2 * math.pi
    assert path.b * later - radius == pytest.approx(0.006, rel=1e-6)


# --- the peg-in-hole automaton on synthetic traces --------------------------------------
def test_normal_layers_to_accept():
    peg = KinematicPeg([(0.0, 0.0), (0.008, -0.004)])
    run, records = drive(peg, PegParams.create(**FAST))
    result = run.result()
    assert result['outcome'] == 'assembled', result
    assert tops_visited(records) == ['APPROACH', 'M1', 'S1', 'M2', 'S2', 'M3', 'ACCEPT']
    leaves = [r.target for r in records]
    assert leaves.index('S2/boundary_location') < leaves.index('S2/search_initialization') \
        < leaves.index('S2/search')
    # Boundary location found the middle of the walls.
    located = next(r for r in records if r.event == 'located')
    assert located.values['centre'] == pytest.approx([0.0, 0.0], abs=1e-3)
    command, _ = run.tick(Sense(999.0, np.zeros(4), np.zeros(4)))
    assert not command.enabled                      # ACCEPT: zero effort
    figures = result['figures']
    assert figures['false_events_recovered'] == 0
    assert figures['boundary_location_s'] > 0.0
    assert set(figures['search_time_per_layer_s']) == {'1', '2'}


def test_aligned_holes_drop_through_two_layers():
    peg = KinematicPeg([(0.0, 0.0), (0.0, 0.0), (-0.006, 0.004)])
    z0_values = []
    run, records = drive(peg, PegParams.create(**FAST),
                         on_tick=lambda r, t: z0_values.append(r.automaton.memory.get('z0')))
    assert run.result()['outcome'] == 'assembled'
    assert tops_visited(records) == ['APPROACH', 'M1', 'S1', 'M2', 'M3', 'S3', 'M4', 'ACCEPT']
    aligned = next(r for r in records if r.event == 'holes aligned')
    assert aligned.source == 'M2' and aligned.target == 'M3'
    assert aligned.values['descent'] > THICKNESS
    found = next(r for r in records if r.event == 'found hole')
    after = next(z for z, t in zip(z0_values, range(len(z0_values)))
                 if z is not None and z < found.values['z'] - 0.005)
    assert after == pytest.approx(found.values['z'] - THICKNESS, abs=1e-9)
    assert run.result()['figures']['holes_aligned_events'] == 1


def test_false_found_hole_recovers_and_continues_the_search():
    peg = KinematicPeg([(0.0, 0.0), (0.009, 0.009)])
    params = PegParams.create(**FAST)
    seen = {}

    def inject(run, t):
        memory = run.automaton.memory
        if run.state == 'S2/search' and 'dropout' not in seen and memory['search']['s'] > 0.02:
            seen['dropout'] = t
            seen['s_before'] = memory['search']['s']
            peg.dropouts.append((t, t + 0.03))
        if 'dropout' in seen and 'resumed' not in seen and run.state == 'S2/search' \
                and t > seen['dropout'] + 0.05:
            seen['resumed'] = memory['search']['s']
    run, records = drive(peg, params, on_tick=inject)
    result = run.result()
    assert result['outcome'] == 'assembled', result
    false = [r for r in records if r.event == 'contacted layer' and r.target.startswith('S2')
             and r.source == 'M3']
    assert len(false) == 1 and abs(false[0].values['descent']) < 0.001
    assert false[0].values['layer'] == 3           # guard values: before the action layer--
    assert seen['resumed'] >= seen['s_before']     # the search variables were not reset
    assert result['figures']['false_events_recovered'] == 1
    visited = tops_visited(records)
    assert visited[-4:] == ['S2', 'M3', 'S2', 'M3'] or visited[-3:] == ['S2', 'M3', 'ACCEPT']
    assert visited[-1] == 'ACCEPT'


def test_unreachable_hole_exhausts_the_search():
    peg = KinematicPeg([(0.0, 0.0), (0.2, 0.2)], wall=0.5)
    run, _ = drive(peg, PegParams.create(search_range_m=0.01, **FAST), centre=(0.0, 0.0))
    result = run.result()
    assert result['outcome'] == 'failed'
    assert 'no hole found on layer 2 within 10 mm' in result['reason']


def test_a_hole_out_of_reach_is_reported_as_no_solution():
    # Layer 2's hole lies beyond where the walls let the layers above slide: the search is
    # held back from its path, and the automaton says the configuration has no solution.
    peg = KinematicPeg([(0.0, 0.0), (0.028, 0.028)], wall=0.01)
    params = PegParams.create(search_range_m=0.03, blocked_lag_m=0.005, **FAST)
    run, records = drive(peg, params)
    result = run.result()
    assert result['outcome'] == 'no_solution', result
    assert 'no reachable hole on layer 2' in result['reason']
    exhausted = next(r for r in records if r.event == 'search exhausted')
    assert exhausted.target == 'NO_SOLUTION' and exhausted.values['blocked_share'] > 0.3


def test_thesis_thresholds_are_the_defaults_and_improved_keeps_release_0_2s():
    thesis, improved = PegParams(), PegParams.create(strategy='improved')
    assert (thesis.pick('found_hole_force_n'), thesis.pick('contact_force_n'),
            thesis.pick('aligned_margin_m'), thesis.pick('drop_detect_m')) \
        == (4.0, 30.0, 0.0, 0.0)
    assert (improved.pick('found_hole_force_n'), improved.pick('contact_force_n'),
            improved.pick('aligned_margin_m'), improved.pick('drop_detect_m')) \
        == (5.0, 24.0, 0.002, 0.003)
    with pytest.raises(ParamError, match='improved_contact_force_n must not exceed'):
        PegParams.create(improved_contact_force_n=31.0)
    with pytest.raises(ParamError, match='drop_detect_m must be >= 0'):
        PegParams.create(drop_detect_m=-0.001)
    with pytest.raises(ParamError, match='search_force_n must be at most 100 N'):
        PegParams.create(search_force_n=1e9)
    with pytest.raises(ParamError, match='search_speed_m_s must be at most 0.2 m/s'):
        PegParams.create(search_speed_m_s=5.0)


@pytest.mark.parametrize('strategy, found', [('thesis', False), ('improved', True)])
def test_found_hole_needs_the_force_near_zero_under_the_thesis_threshold(strategy, found):
    # The sensed force dips to 4.5 N for 30 ms during the search of layer 2 (surface
    # unevenness): above the thesis' ~0 N (4 N), below release 0.2's 5 N.
    peg = KinematicPeg([(0.0, 0.0), (0.009, 0.009)])
    seen = {}

    def inject(run, t):
        if run.state == 'S2/search' and 'dip' not in seen \
                and run.automaton.memory['search']['s'] > 0.02:
            seen['dip'] = t
            peg.dropouts.append((t, t + 0.03, 4.5))
    run, records = drive(peg, PegParams.create(strategy=strategy, **FAST),
                         centre=(0.0, 0.0) if strategy == 'improved' else None,
                         on_tick=inject)
    assert run.result()['outcome'] == 'assembled'
    dip = seen['dip']
    early = [r for r in records if r.event == 'found hole' and dip <= r.time <= dip + 0.05]
    assert bool(early) == found
    assert (run.result()['figures']['false_events_recovered'] > 0) == found


class RimSlidingPeg(KinematicPeg):
    """A peg that slides into each hole along its rim: it senses `rim_n` while it falls."""

    def __init__(self, holes, *, rim_n: float, **kwargs) -> None:
        super().__init__(holes, **kwargs)
        self.rim_n = rim_n

    def step(self, t: float, command: Command) -> Sense:
        z = self.xyz[2]
        sense = super().step(t, command)
        if self.xyz[2] < z - 1e-9 and z < self.tops[0] + 1e-9:    # falling inside the stack
            sense.wrench[2] = self.rim_n + NOISE_N * self.noise.standard_normal()
        return sense


@pytest.mark.parametrize('found_hole_n, assembled', [(4.0, True), (1.0, False)])
def test_a_peg_sliding_in_along_the_rim_is_a_found_hole_under_the_thesis_threshold(
        found_hole_n, assembled):
    # Measured on the fixture (seed 0, layer 5): 2-3 N sensed all the way down the hole. The
    # thesis' ~0 N read as 4 N sees that fall; 1 N does not, and the automaton, one layer
    # behind the peg, never reaches ACCEPT (in 3x the 13 s the 4 N run takes).
    peg = RimSlidingPeg([(0.0, 0.0), (0.009, 0.009), (0.0, -0.008)], rim_n=2.5)
    run, records = drive(peg, PegParams.create(found_hole_force_n=found_hole_n, **FAST),
                         seconds=40.0)
    assert (run.result()['outcome'] == 'assembled') == assembled
    found = [r for r in records if r.event == 'found hole']
    if assembled:
        assert len(found) == 3 and run.result()['figures']['false_events_recovered'] == 0


@pytest.mark.parametrize('strategy, margin', [('thesis', 0.0), ('improved', 0.002)])
def test_holes_aligned_fires_one_layer_thickness_plus_the_strategys_margin(strategy, margin):
    peg = KinematicPeg([(0.0, 0.0), (0.0, 0.0), (-0.006, 0.004)])
    run, records = drive(peg, PegParams.create(strategy=strategy, **FAST),
                         centre=(0.0, 0.0) if strategy == 'improved' else None)
    assert run.result()['outcome'] == 'assembled'
    aligned = next(r for r in records if r.event == 'holes aligned')
    # The peg falls 0.05 mm per tick: the event fires within a tick of the threshold.
    assert THICKNESS + margin < aligned.values['descent'] <= THICKNESS + margin + 1e-4


def test_improved_strategy_skips_boundary_location():
    peg = KinematicPeg([(0.0, 0.0), (0.006, -0.006)])
    run, records = drive(peg, PegParams.create(strategy='improved', **FAST),
                         centre=(0.0, 0.0))
    assert run.result()['outcome'] == 'assembled'
    assert not any('boundary_location' in r.target for r in records)
    assert run.result()['figures']['boundary_location_s'] == 0.0


def test_a_drop_before_the_press_is_established_is_a_found_hole():
    # Boundary location ends in the corner (-wall, -wall), right over layer 2's hole: the
    # search initialization's press starts there, the peg falls before Fz ever reaches the
    # established level, so there is no force transition; the fall itself reveals the hole.
    peg = KinematicPeg([(0.0, 0.0), (-0.02, -0.02)])
    run, records = drive(peg, PegParams.create(drop_detect_m=0.003, **FAST))
    found = next(r for r in records if r.event == 'found hole' and r.source.startswith('S2'))
    assert found.source == 'S2/search_initialization'
    assert abs(found.values['fz']) < 5 * NOISE_N and found.values['z'] < peg.tops[1] - 0.003
    contact = next(r for r in records if r.source == 'M3' and r.event == 'contacted layer')
    # z0 is the surface the search started on, so the descent check sees one layer.
    assert contact.target == 'ACCEPT'
    assert contact.values['z0'] == pytest.approx(peg.tops[1], abs=1e-6)
    assert run.result()['outcome'] == 'assembled'
    assert run.result()['figures']['false_events_recovered'] == 0


# --- the other reusable behaviours ------------------------------------------------------
def context_at(t, pose=(0.4, 0.3, 0.2, 0.1), wrench=(0.0, 0.0, 20.0, 0.0)):
    from assembly_supervisor.automaton import Context
    ctx = Context({})
    ctx.sense = Sense(t, np.array(pose, float), np.array(wrench, float))
    return ctx


def test_rotational_search_sweeps_and_stops_on_a_moment():
    from assembly_supervisor.behaviours import RotationalSearch
    search = RotationalSearch(amplitude_rad=0.2, rate_rad_s=0.4, sweeps=2, force_n=20.0,
                              established_n=15.0, moment_limit_nm=1.0)
    search.start(context_at(0.0))
    yaws = [search.tick(context_at(t)).pose[3] - 0.1 for t in np.arange(0.0, 1.55, 0.05)]
    assert max(yaws) == pytest.approx(0.2, abs=0.021) and min(yaws) == pytest.approx(
        -0.2, abs=0.021)
    assert search.status == 'exhausted'            # 3 amplitudes of travel = 2 half-sweeps
    command = search.tick(context_at(1.5))
    assert command.force[2] == -20.0 and np.isnan(command.force[3])
    blocked = RotationalSearch(amplitude_rad=0.2, rate_rad_s=0.4, sweeps=5, force_n=20.0,
                               established_n=15.0, moment_limit_nm=1.0)
    blocked.start(context_at(0.0))
    blocked.tick(context_at(0.1, wrench=(0, 0, 20.0, 1.5)))
    assert blocked.status == 'blocked'


def test_retract_and_release_and_depart():
    from assembly_supervisor.behaviours import ReleaseAndDepart, Retract
    retract = Retract(height_m=0.02, speed_m_s=0.01)
    retract.start(context_at(0.0))
    assert retract.tick(context_at(1.0)).pose[2] == pytest.approx(0.21)
    assert retract.status is None
    command = retract.tick(context_at(3.0))
    assert command.pose[2] == pytest.approx(0.22) and retract.status == 'arrived'
    assert command.gripper is None
    depart = ReleaseAndDepart(height_m=0.02, speed_m_s=0.01, settle_s=0.5)
    depart.start(context_at(0.0))
    waiting = depart.tick(context_at(0.4))
    assert waiting.gripper is False and waiting.pose[2] == pytest.approx(0.2)
    assert not waiting.velocity.any()
    rising = depart.tick(context_at(1.5))
    assert rising.gripper is False and rising.pose[2] == pytest.approx(0.21)
    assert rising.velocity[2] == pytest.approx(0.01)


@pytest.mark.parametrize('controller, extra', [('nac', 0.0), ('ifc', 12.0)])
def test_under_ifc_the_presses_carry_the_uncompensated_nut_friction(controller, extra):
    peg = KinematicPeg([(0.0, 0.0), (0.008, -0.004)])
    automaton = peg_in_hole_automaton(knowledge_for(peg), PegParams.create(controller=controller))
    assert automaton.states['M2'].behaviour.force_n == 30.0 + extra
    assert automaton.states['S2/search'].behaviour.force_n == 20.0 + extra
    assert automaton.states['S2/search_initialization'].behaviour.force_n == 20.0 + extra
