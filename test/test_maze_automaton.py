"""The peg-in-maze automaton on synthetic traces: identification of each layer type, a
backtrack-and-turn through a DS layer, giving up, and never reading the configuration.

A kinematic stand-in for the plant: the peg follows the attractor in x, y; its key's yaw
follows the attractor's yaw unless the layer the key is in stops it (SS: +-2.5 deg around its
slot, DS: +-32.5 deg around either slot, C: free), and the stop reads as a z moment (the yaw
spring's 5 N m/rad times the lag); pressed and unsupported it falls; it rests on a layer whose
hole it is not over, or whose slots do not take the key's direction: then on its key alone,
which tilts the wrench (the centre of pressure 31 mm out along the key). Its yaw stays in
the tool's reach over the maze (J4's +-277 deg: -195..+350 deg there); J4's limit stops it
with no z moment at the sensor.
"""

import math

import numpy as np
import pytest

from adept_common.params import ParamError
from adept_nac.admittance import AdmittanceController, default_gains, ForceOverride
from adept_sim.fixtures.peg_in_maze import oracle, parse_configuration
from assembly_supervisor.assemblies.layers import PegKnowledge
from assembly_supervisor.assemblies.peg_in_maze import (controller_settings, maze_automaton,
                                                        maze_figures, MazeParams)
from assembly_supervisor.assembly import AssemblyRun
from assembly_supervisor.automaton import Command, Context, Sense
from assembly_supervisor.behaviours import Turn

pytestmark = pytest.mark.unit

DT = 1e-3
THICKNESS = 0.011
TOP = 0.2
SS_HALF = math.radians(2.5)
DS_HALF = math.radians(32.5)
K_YAW = 5.0
YAW_REACH = (math.radians(-195.0), math.radians(350.0))


def angle_off(yaw: float, direction: float) -> float:
    """Signed angle of yaw from direction, in (-pi, pi]."""
    return math.remainder(yaw - direction, 2 * math.pi)


class KinematicMaze:
    """A keyed peg over six layers; every hole at `hole` (x, y); clearance 3 mm."""

    def __init__(self, configuration: str, *, hole=(0.0, 0.0), clearance=0.003,
                 tilt: bool = True, false_bearing=None, holes: dict = None,
                 loose=None, ss_half=SS_HALF, ds_half=DS_HALF, false_stop=None,
                 refuse=None) -> None:
        self.layers = parse_configuration(configuration)
        self.ss_half, self.ds_half = ss_half, ds_half   # the key's play either side
        self.loose = loose                  # (layer, t): it lets the key turn freely until t
        # (layer, yaw): a C layer stops the key turning below yaw, once (a brush of its rim)
        self.false_stop = false_stop
        self.stopped = False                # the false stop has been felt
        # (layer, way, t): the layer refuses the key along +1/-1 x until t, though it takes
        # it (a stack that holds the peg off)
        self.refuse = refuse
        self.t = 0.0                        # the time of the last step
        self.holes = holes or {}            # layer -> (x, y): where it differs from `hole`
        self.tilt = tilt                    # False: a sensor without tilt moments
        self.false_bearing = false_bearing  # ((x, y), r[, way]): the key seems to bear there
        self.hole = np.array(hole, float)
        self.clearance = clearance
        self.tops = [TOP - i * THICKNESS for i in range(len(self.layers))]
        self.floor = self.tops[-1] - THICKNESS
        self.xyz = np.array([0.06, 0.0, TOP + 0.02])
        self.yaw = 0.0

    def key_layer(self) -> int:
        """The layer (1-based) the key is in, 0 above the stack or on the floor."""
        for i, top in enumerate(self.tops, start=1):
            if top - THICKNESS - 1e-9 <= self.xyz[2] < top - 1e-9:
                return i
        return 0

    def yaw_window(self, layer: int, yaw: float):
        """(low, high) of the key's yaw inside a layer, around where it is; None: free."""
        if layer == 0 or self.layers[layer - 1].kind == 'C':
            return None
        kind = self.layers[layer - 1]
        half = self.ss_half if kind.kind == 'SS' else self.ds_half
        centre = 0.0 if math.cos(yaw) > 0 else math.pi
        if kind.kind == 'SS':
            centre = 0.0 if kind.direction > 0 else math.pi
        base = yaw - angle_off(yaw, centre)
        return base - half, base + half

    def admits(self, layer: int, yaw: float) -> bool:
        if self.refuse is not None and layer == self.refuse[0] and self.t < self.refuse[2] \
                and math.cos(yaw) * self.refuse[1] > 0:
            return False
        kind = self.layers[layer - 1]
        if kind.kind == 'C':
            return True
        if kind.kind == 'SS':
            return abs(angle_off(yaw, 0.0 if kind.direction > 0 else math.pi)) < self.ss_half
        return min(abs(angle_off(yaw, 0.0)), abs(angle_off(yaw, math.pi))) < self.ds_half

    def support(self) -> tuple:
        """(height the peg rests at, whether only its key bears there)."""
        for i, top in enumerate(self.tops, start=1):
            hole = np.array(self.holes.get(i, self.hole), float)
            over = np.linalg.norm(self.xyz[:2] - hole) <= self.clearance
            if self.xyz[2] >= top - 1e-9 and not (over and self.admits(i, self.yaw)):
                return top, over
        return self.floor, False

    def bearing(self, key_only: bool) -> bool:
        if self.false_bearing is not None:
            (x, y), r, *way = self.false_bearing    # way: only with the key along +1/-1 x
            if not way or math.cos(self.yaw) * way[0] > 0:
                key_only = key_only or np.hypot(self.xyz[0] - x, self.xyz[1] - y) <= r
        return self.tilt and key_only

    def step(self, t: float, command: Command) -> Sense:
        self.t = t
        self.xyz[:2] = command.pose[:2]
        layer = self.key_layer()
        loose = self.loose is not None and layer == self.loose[0] and t < self.loose[1]
        window = None if loose else self.yaw_window(layer, self.yaw)
        if self.false_stop is not None and window is None and layer == self.false_stop[0]:
            self.stopped = self.stopped or self.yaw <= self.false_stop[1] + 1e-3
            if not (self.stopped and self.yaw > 0.0):
                window = (self.false_stop[1], math.inf)
            else:
                self.false_stop = None              # felt once, then gone
        target = min(max(float(command.pose[3]), YAW_REACH[0]), YAW_REACH[1])  # J4's limit
        self.yaw = target if window is None else min(max(target, window[0]), window[1])
        mz = -K_YAW * (target - self.yaw)
        fz = 0.0
        tilt = np.zeros(2)
        if math.isfinite(command.force[2]):
            support, key_only = self.support()
            if self.xyz[2] > support + 1e-9:
                self.xyz[2] = max(support, self.xyz[2] - 0.05 * DT)
            else:
                self.xyz[2] = support
                fz = -command.force[2]
                if self.bearing(key_only):
                    # Fz up at 31 mm along the key: (Mx, My) = (y Fz, -x Fz).
                    x, y = 0.031 * math.cos(self.yaw), 0.031 * math.sin(self.yaw)
                    tilt = np.array([y * fz, -x * fz])
        else:
            self.xyz[2] = max(self.support()[0], float(command.pose[2]))
        return Sense(t=t, pose=np.array([*self.xyz, self.yaw]),
                     wrench=np.array([0.0, 0.0, fz, mz]), tilt=tilt)


FAST = dict(spiral_speed_m_s=0.03, search_range_m=0.01, spiral_pitch_m=0.002,
            approach_speed_m_s=0.2, init_speed_m_s=0.05, turn_rate_rad_s=2.0,
            identify_rate_rad_s=1.0)


def run_maze(configuration: str, seconds: float = 600.0, peg_options=None, **values):
    peg = KinematicMaze(configuration, **(peg_options or {}))
    knowledge = PegKnowledge(layers=6, first_hole=(0.0, 0.0), approach=(0.06, 0.0),
                             layer1_top_z=TOP, clearances=(0.003,) * 6, centre=(0.0, 0.0))
    automaton = maze_automaton(knowledge, MazeParams.create(**dict(FAST, **values)))
    run = AssemblyRun(automaton, task='peg_in_maze', seed=0, controller='test', strategy='',
                      figures=maze_figures)
    sense = peg.step(0.0, Command(pose=np.array([*peg.xyz, 0.0])))
    run.start(sense)
    records, t = [], 0.0
    while not run.finished and t < seconds:
        command, new = run.tick(sense)
        records.extend(new)
        t += DT
        sense = peg.step(t, command)
    return run, records


def test_a_maze_without_detours_is_assembled_without_identifying():
    run, _ = run_maze('C,SS+,SS+,DS,C,C')
    result = run.result()
    assert result['outcome'] == 'assembled', result
    assert result['figures']['turns'] == 0 and result['figures']['identifications'] == []


def test_the_thesis_case_backtracks_through_the_ds_layer_and_turns_in_the_c_above():
    run, records = run_maze('C,SS+,C,DS,SS-,C')
    result = run.result()
    figures = result['figures']
    assert result['outcome'] == 'assembled', result
    # The search below the DS layer failed with the key along +x: layer 4 identified (DS),
    # layer 3 identified (C) one layer up, the key turned there, then down through 4 and 5.
    assert figures['layers_identified'] == {'3': 'C', '4': 'DS'}
    assert figures['backtracks'] == 1 and figures['turns'] == 1
    ds = [i for i in figures['identifications'] if i['type'] == 'DS'][0]
    assert 50 <= ds['width_deg'] <= 70              # two stops ~65 deg apart
    events = [r.event for r in records]
    assert events.count('level with the layer above') == 0     # identifying 3 raised it
    assert events.count('turned around') == 1


@pytest.mark.parametrize('configuration, layer, kind', [
    ('C,SS+,DS,SS-,C,C', '3', 'DS'),     # under the DS layer an SS the other way; SS above
    ('C,C,SS+,SS-,DS,C', '3', 'SS'),     # two SS the opposite ways, one on the other
])
def test_a_futile_configuration_is_given_up_naming_the_layers(configuration, layer, kind):
    assert not oracle(configuration)['solvable']
    run, _ = run_maze(configuration)
    result = run.result()
    assert result['outcome'] == 'no_solution', result
    assert result['reason'].startswith('no solution: layer')
    assert result['figures']['layers_identified'][layer] == kind


@pytest.mark.parametrize('configuration, outcome, expected', [
    # key +x refused by layer 5 (SS-): layer 4 DS (wide stops), layer 3 C (no stop)
    ('C,C,SS+,DS,SS-,C', 'no_solution', [(4, 'DS', 65.0), (3, 'SS', 5.0)]),
    ('C,SS-,C,DS,SS+,C', 'assembled', [(4, 'DS', 65.0), (3, 'C', None)]),
    ('C,C,SS+,SS-,DS,C', 'no_solution', [(3, 'SS', 5.0)]),
    ('C,SS+,C,SS-,DS,C', 'assembled', [(3, 'C', None)]),
])
def test_identification_tells_each_layer_type_by_its_stops(configuration, outcome, expected):
    run, _ = run_maze(configuration)
    result = run.result()
    assert result['outcome'] == outcome, result
    found = [(i['layer'], i['type'], i['width_deg']) for i in
             result['figures']['identifications']]
    assert [f[:2] for f in found] == [e[:2] for e in expected]
    for (_, _, width), (_, _, want) in zip(found, expected):
        assert (width is None) == (want is None)
        if want is not None:
            assert width == pytest.approx(want, abs=2.0)


@pytest.mark.parametrize('configuration, outcome, expected', [
    ('C,C,SS+,SS-,DS,C', 'no_solution', [(3, 'SS', 35.0)]),
    ('C,SS-,C,DS,SS+,C', 'assembled', [(4, 'DS', 77.0), (3, 'C', None)]),
])
def test_the_default_threshold_tells_the_widest_ss_from_the_narrowest_ds_read(
        configuration, outcome, expected):
    # In the simulation the stops read about 14 deg wider than the slots: SS 16-35 deg, DS
    # 77-94 deg over 60 identifications. The kinematic layers here have exactly the widest
    # SS and the narrowest DS reading (30 deg, the old threshold, read the SS one as DS).
    options = dict(ss_half=math.radians(17.5), ds_half=math.radians(38.5))
    run, _ = run_maze(configuration, peg_options=options)
    result = run.result()
    assert result['outcome'] == outcome, result
    found = [(i['layer'], i['type'], i['width_deg']) for i in
             result['figures']['identifications']]
    assert [f[:2] for f in found] == [e[:2] for e in expected]
    assert found[0][2] == pytest.approx(expected[0][2], abs=2.0)
    assert result['figures']['corrections'] == []


def test_a_layer_is_identified_within_the_tools_reach_with_the_key_along_minus_x():
    # Layer 3 (SS-) refuses +x: the key turns in layer 2 (C) to -x, goes down through 3 and
    # 4 (DS), and layer 5 (SS+) refuses -x. Identifying layer 4 around -x turns +-100 deg:
    # around -180 deg its stop at -212 deg lies beyond J4's reach (-195 deg), so the key's
    # -x is +180 deg, and the yaw never leaves the reach.
    run, records = run_maze('C,C,SS-,DS,SS+,C')
    result = run.result()
    assert result['outcome'] == 'no_solution', result
    found = [(i['layer'], i['type']) for i in result['figures']['identifications']]
    assert found == [(2, 'C'), (4, 'DS'), (3, 'SS')]
    assert result['figures']['turns'] == 1
    assert run.automaton.memory['key_yaw'] == pytest.approx(math.pi)


def test_a_turn_the_robot_cannot_follow_is_blocked_not_arrived():
    # The key's yaw held 1 rad short of the attractor with no moment (a joint at its limit,
    # unfelt): the turn reports 'blocked' at the robot's yaw, never 'arrived'.
    turn = Turn(lambda ctx: 2.0, rate_rad_s=2.0, moment_limit_nm=0.5, stop_s=0.05)
    ctx = Context({})
    statuses = []
    for k in range(4000):
        t = k * DT
        ctx.sense = Sense(t=t, pose=np.array([0.0, 0.0, 0.1, min(2.0 * t, 1.0)]),
                          wrench=np.zeros(4))
        if k == 0:
            turn.start(ctx)
        turn.tick(ctx)
        statuses.append(turn.status)
    assert 'arrived' not in statuses
    assert statuses[-1] == 'blocked'
    assert ctx.memory['stop_yaw'] == pytest.approx(1.0)


def test_a_key_bearing_alone_ends_a_futile_search_where_the_hole_is():
    # Layer 3 (SS-) refuses the key along +x. Without tilt moments the search runs its whole
    # spiral; with them it ends at the probe around where the key bore, and the search after
    # the turn in layer 2 starts there.
    wide = dict(search_range_m=0.02)
    plain, plain_records = run_maze('C,C,SS-,SS-,DS,C', peg_options=dict(tilt=False), **wide)
    tilted, records = run_maze('C,C,SS-,SS-,DS,C', **wide)
    for run in (plain, tilted):
        assert run.result()['outcome'] == 'assembled', run.result()
    events = [r.event for r in records]
    assert events.count('key blocked over a hole') == 1
    assert 'key blocked over a hole' not in [r.event for r in plain_records]
    bore = tilted.automaton.memory['bearing_at'][2]
    assert np.hypot(*bore) <= 0.003 + 0.006          # within the probe of the hole
    assert tilted.result()['total_time_s'] < plain.result()['total_time_s'] - 5.0
    assert tilted.result()['figures']['probes'] == 1


def test_a_false_bearing_is_probed_and_the_search_goes_on():
    # Layer 3's hole lies 5 mm off the others; on the way to it the key seems to bear
    # (a key tip on a C rim, a key beside an SS slot): the probe finds the hole.
    run, records = run_maze('C,SS+,SS+,DS,C,C', bearing_time_s=0.01,
                            peg_options=dict(holes={3: (-0.005, 0.0)},
                                             false_bearing=((0.003, 0.0), 0.0025)))
    result = run.result()
    assert result['outcome'] == 'assembled', result
    assert result['figures']['probes'] >= 1
    assert result['figures']['turns'] == 0
    assert 'key blocked over a hole' not in [r.event for r in records]


def test_a_verdict_resting_on_a_probe_is_searched_in_full_first():
    # A false bearing whose probe finds nothing, in layer 2 (SS+): "no solution" would end
    # the run; the search goes on in full (no probe) and finds layer 3's hole.
    run, records = run_maze('C,SS+,SS+,DS,C,C', bearing_time_s=0.01, probe_radius_m=0.002,
                            peg_options=dict(holes={3: (-0.005, 0.0)},
                                             false_bearing=((0.002, 0.0), 0.0015)))
    result = run.result()
    events = [r.event for r in records]
    assert 'key blocked over a hole' in events
    assert result['outcome'] == 'assembled', result
    assert result['reason'] == '' and result['figures']['turns'] == 0


@pytest.mark.parametrize('full_pitch, outcome', [(0.003, 'assembled'), (0.006, 'no_solution')])
def test_the_search_in_full_runs_its_own_finer_spiral_from_the_centre(full_pitch, outcome):
    # Layer 3's hole, 5 mm off, admits the peg within 1.5 mm only: the 6 mm spiral passes
    # 2 mm from it. A false bearing's probe ends "key blocked", and the search in full that
    # confirms the give-up starts again from its centre at full_search_pitch_m: at 3 mm it
    # finds the hole, at the search's own 6 mm it cannot (seed 5044 gave up so).
    run, records = run_maze('C,SS+,SS+,DS,C,C', bearing_time_s=0.01, probe_radius_m=0.002,
                            spiral_pitch_m=0.006, full_search_pitch_m=full_pitch,
                            peg_options=dict(clearance=0.0015, holes={3: (-0.005, 0.0)},
                                             false_bearing=((0.002, 0.0), 0.0015)))
    result = run.result()
    assert 'key blocked over a hole' in [r.event for r in records]
    assert result['figures']['full_searches'] >= 1
    assert result['outcome'] == outcome, result


@pytest.mark.parametrize('blocked_at', [(0.002, 0.0), None])
def test_a_false_probe_the_other_way_through_a_ds_layer_is_searched_in_full(blocked_at):
    # C,DS,SS+,SS-,C,C is futile, and proving it takes the key along +x into layer 3 (SS+).
    # A false bearing at depth 2 ends +x's probe "key blocked"; the key then goes -x through
    # the DS layer (a backtrack), which layer 3 refuses for true. Before giving up, +x is
    # searched in full: back up to layer 1, turn, down again (seed 7008 failed there: "no
    # hole found on layer 3 with the key either way"). Without the false bearing, the same
    # verdict with no such detour.
    options = dict(holes={3: (-0.005, 0.0), 4: (-0.005, 0.0)})
    if blocked_at is not None:
        options['false_bearing'] = (blocked_at, 0.0015)
    run, records = run_maze('C,DS,SS+,SS-,C,C', bearing_time_s=0.01, probe_radius_m=0.002,
                            peg_options=options)
    result = run.result()
    assert result['outcome'] == 'no_solution', result
    assert 'layer 3 (SS) holds it that way' in result['reason']
    assert result['figures']['depth_reached'] == 3
    expected = 2 if blocked_at is not None else 0
    assert result['figures']['backtracks'] == expected


def test_a_ds_reading_the_key_contradicts_is_corrected_to_ss_and_given_up():
    # Layer 2 (SS+) read as DS (stops 5 deg apart against a 3 deg threshold: seed 5041 read
    # 30.6 deg against 30). Layer 3 (SS-) refuses +x: back up to layer 1, turn; layer 2 then
    # refuses -x after taking +x, which a DS layer never does: it is SS, and no solution.
    # Before the correction the backtrack, turn and way down repeated until the timeout.
    configuration = 'C,SS+,SS-,C,DS,C'
    assert not oracle(configuration)['solvable']
    run, _ = run_maze(configuration, seconds=300.0, ss_max_width_rad=math.radians(3.0))
    result = run.result()
    figures = result['figures']
    assert result['outcome'] == 'no_solution', result
    assert [(i['layer'], i['type']) for i in figures['identifications']] == [(2, 'DS')]
    assert figures['corrections'] == [{'layer': 2, 'from': 'DS', 'to': 'SS'}]
    assert figures['layers_identified'] == {'2': 'SS'}
    assert figures['backtracks'] == 1 and figures['turns'] == 1
    assert 'refused the key pointing -x after taking it +x' in result['reason']


def test_a_layer_read_as_c_whose_stop_blocks_the_turn_is_identified_again():
    # Layer 2 (SS+) lets the key turn freely while it is first identified (a stop unfelt:
    # seed 5037 read its SS as C), then stops it: the turn there is blocked after every
    # shift, the layer is identified again (SS) and that verdict decides: no solution.
    configuration = 'C,SS+,DS,SS-,C,C'
    assert not oracle(configuration)['solvable']
    free, records = run_maze(configuration, peg_options=dict(loose=(2, math.inf)))
    assert free.result()['outcome'] == 'assembled'      # the turn in "C" went through
    misread = [r.time for r in records if r.event == 'no stop: C'][0]
    run, records = run_maze(configuration, peg_options=dict(loose=(2, misread + 1e-3)))
    result = run.result()
    assert result['outcome'] == 'no_solution', result
    found = [(i['layer'], i['type']) for i in result['figures']['identifications']]
    assert found == [(3, 'DS'), (2, 'C'), (2, 'SS')]
    assert result['figures']['layers_identified'] == {'2': 'SS', '3': 'DS'}
    events = [r.event for r in records]
    assert events.count('turn blocked') == MazeParams().turn_shifts + 1
    assert result['figures']['turns'] == 0


@pytest.mark.parametrize('stop_deg', [-30.0, -95.0])
def test_a_false_stop_in_a_c_layer_is_identified_c_within_the_timeout(stop_deg):
    # The thesis' case at the default identification rate; layer 3 (C) stops the key once,
    # clockwise at stop_deg: counter-clockwise from there past the range, "one stop only: C",
    # back to the key's direction. From -95 deg that takes 23 s of turning: seed 7110's run
    # failed "timeout: 20 s in IDENTIFY" when the state had move_timeout_s (20 s) for it.
    run, records = run_maze('C,SS+,C,DS,SS-,C', identify_rate_rad_s=0.3,
                            peg_options=dict(false_stop=(3, math.radians(stop_deg))))
    result = run.result()
    assert result['outcome'] == 'assembled', result
    assert result['figures']['layers_identified'] == {'3': 'C', '4': 'DS'}
    events = [r.event for r in records]
    assert events.count('one stop only: C') == 1
    if stop_deg < -90:
        start = [r.time for r in records if r.target == 'IDENTIFY/level'][-1]
        end = [r.time for r in records if r.event == 'identified'][-1]
        assert end - start > 20.0


def test_the_automaton_is_built_from_the_layout_never_the_configuration():
    from types import SimpleNamespace
    from adept_sim.fixtures.peg_in_maze import maze_task
    from assembly_supervisor.assemblies.peg_in_maze import build
    task = maze_task(7, 'C,SS+,C,DS,SS-,C')
    # Only the layout (no configuration to read): the same automaton is built.
    automaton = build(SimpleNamespace(layout=task.layout), MazeParams.create())
    assert sorted(automaton.states) == sorted(build(task, MazeParams.create()).states)


@pytest.mark.parametrize('values, message', [
    (dict(identify_range_rad=4.0), 'below pi'),
    (dict(ss_max_width_rad=2.0), 'below identify_range_rad'),
    (dict(identify_lift_m=0.003), 'inside its 11 mm layer'),
    (dict(search_force_n=150.0), 'at most 100 N'),
    (dict(turn_rate_rad_s=-1.0), 'positive number'),
    (dict(xy_max_speed_m_s=-0.03), 'xy_max_speed_m_s must be >= 0'),
    (dict(xy_max_speed_m_s=5.0), 'xy_max_speed_m_s must be at most'),
    (dict(staged_radius_m=-0.01), 'staged_radius_m must be >= 0'),
    (dict(staged_radius_m=float('nan')), 'staged_radius_m must be finite'),
])
def test_parameters_are_validated(values, message):
    with pytest.raises(ParamError, match=message):
        MazeParams.create(**values)


@pytest.mark.parametrize('speed', [0.0, 0.03, 0.05])
def test_the_maze_gains_hold_a_peg_released_from_a_rim_to_its_speed(model, ident, speed):
    """Held against a rim by the 40 N pull of its capped attractor, then free (seed 7014).

    With the maze's gains (controller_settings) the NAC model's x-y speed stays within
    xy_max_speed_m_s; with 0 (no cap) it ran at more than twice 30 mm/s into the next rim.
    """
    params = MazeParams.create(xy_max_speed_m_s=speed)
    controller = AdmittanceController(model, ident, default_gains(**controller_settings(params)),
                                      dt_s=DT, mode='nac')
    q = np.array([0.3, math.pi / 2, -0.1, 0.2])
    controller.reset(q)
    pose = model.forward_kinematics(q)
    target = pose + np.array([0.03, 0.03, 0.0, 0.0])          # beyond the 20 mm cap
    held = np.array([-params.xy_max_force_n, -params.xy_max_force_n, 0.0, 0.0])
    for _ in range(300):
        controller.update(q, np.zeros(4), target, np.zeros(4), held, ForceOverride.none())
    fastest = 0.0
    for _ in range(1500):
        controller.update(q, np.zeros(4), target, np.zeros(4), np.zeros(4),
                          ForceOverride.none())
        velocity = model.jacobian(controller.theta) @ controller.omega
        fastest = max(fastest, float(np.abs(velocity[:2]).max()))
    if speed:       # capped with the Jacobian of the step before: 0.1% for its change
        assert fastest <= speed * 1.001
    else:
        assert fastest > 2 * 0.03


@pytest.mark.parametrize('clearance, full_searches', [(0.0015, 1), (0.003, 0)])
def test_no_hole_below_a_c_layer_either_way_is_searched_in_full_first(
        clearance, full_searches):
    # Layer 2 (SS-) refuses the key along +x; its hole and those below lie 5 mm off layer
    # 1's. With 1.5 mm of clearance the 6 mm spirals pass it by both ways: the run would
    # fail "no hole found on layer 2 with the key either way" (as seed 5027 and, with the
    # speed cap, 7011 did). Each way not yet searched in full is, first the way the key
    # points (-x): at 3 mm it finds the hole. With 3 mm of clearance the plain -x search
    # finds it, and nothing is searched in full.
    holes = {layer: (-0.005, 0.0) for layer in range(2, 7)}
    run, records = run_maze('C,SS-,C,DS,SS-,C', spiral_pitch_m=0.006,
                            full_search_pitch_m=0.003,
                            peg_options=dict(clearance=clearance, holes=holes, tilt=False))
    result = run.result()
    assert result['outcome'] == 'assembled', result
    assert result['figures']['full_searches'] == full_searches
    assert result['figures']['turns'] == 1
    exhausted = [r.event for r in records].count('search exhausted')
    assert exhausted == 1 + full_searches        # +x, then -x when it missed


@pytest.mark.parametrize('false_bearing', [True, False])
def test_a_false_probe_below_a_c_layer_searches_the_way_the_key_points_in_full_first(
        false_bearing):
    # Layer 2 (SS-) refuses +x; its hole and those below lie 5 mm off where the peg lands on
    # it. A false bearing 4 mm the other way (with the key along +x: a key's tip on a rim)
    # ends +x's probe "key blocked" there; the -x search from that point (6 mm of range)
    # cannot reach the hole, 8-9 mm off, and runs out. That point
    # was false: -x is searched in full from where the peg landed, with no turn back to +x,
    # whose search in full pushed layer 2 out of reach (seed 5027); the old order failed
    # here, its searches in full both from the false point. Without the false bearing the
    # probe is true (the key over the hole) and the -x search from it finds the hole.
    holes = {layer: (-0.005, 0.0) for layer in range(2, 7)}
    options = dict(clearance=0.0015, holes=holes)
    if false_bearing:
        options['false_bearing'] = ((0.004, 0.0), 0.0015, +1)
    run, records = run_maze('C,SS-,C,DS,SS-,C', bearing_time_s=0.01, probe_radius_m=0.002,
                            search_range_m=0.006, spiral_pitch_m=0.002,
                            full_search_pitch_m=0.002, peg_options=options)
    result = run.result()
    assert result['outcome'] == 'assembled', result
    assert result['figures']['turns'] == 1
    assert result['figures']['full_searches'] == (1 if false_bearing else 0)
    assert [r.event for r in records].count('key blocked over a hole') == 1


def test_both_ways_probed_below_a_c_layer_search_the_later_way_in_full_first():
    # Layer 2 (SS-) refuses +x: the +x probe ends "key blocked", truly; the key turns in
    # layer 1 (C) and the -x search from there ends in a probe too, falsely: layer 2 holds
    # the key off until that probe has ended (as seed 5018's stack did). -x, the later way,
    # is searched in full first, from where the peg landed, with no turn, and the peg goes
    # through. The other order turned back and searched +x in full first: on 5018 the
    # wrong way's search pushed layer 5 out of reach, and the run failed.
    holes = {layer: (-0.005, 0.0) for layer in range(2, 7)}
    values = dict(bearing_time_s=0.01, probe_radius_m=0.002)
    options = dict(holes=holes, refuse=(2, -1, math.inf))
    _, records = run_maze('C,SS-,C,DS,SS-,C', peg_options=options, **values)
    blocked = [r.time for r in records if r.event == 'key blocked over a hole']
    assert len(blocked) >= 2
    options['refuse'] = (2, -1, blocked[1] + 1e-3)
    run, records = run_maze('C,SS-,C,DS,SS-,C', peg_options=options, **values)
    result = run.result()
    assert result['outcome'] == 'assembled', result
    events = [r.event for r in records]
    assert events.count('key blocked over a hole') == 2
    assert result['figures']['full_searches'] == 1
    assert result['figures']['turns'] == 1             # no turn back to +x


def test_both_ways_probed_below_a_c_layer_the_first_probe_false_searches_both_in_full():
    # Layer 2 (SS+) takes +x. A false bearing 4 mm the other way ends +x's probe "key
    # blocked"; the key turns, the -x search from there reaches the hole, whose slot refuses
    # -x: a true probe. -x is searched in full first (from where the peg landed, once: its
    # probe is covered by it), then the key turns and +x is searched in full: through.
    holes = {layer: (-0.005, 0.0) for layer in range(2, 7)}
    run, records = run_maze('C,SS+,C,SS-,DS,C', bearing_time_s=0.01, probe_radius_m=0.002,
                            peg_options=dict(holes=holes, false_bearing=((0.004, 0.0), 0.0015)))
    result = run.result()
    assert result['outcome'] == 'assembled', result
    at_2 = [r for r in records if r.values.get('depth') == 1]
    blocked = [k for k, r in enumerate(at_2) if r.event == 'key blocked over a hole']
    assert len(blocked) == 2
    after = [(r.event, r.values['key_yaw_deg']) for r in at_2[blocked[1] + 1:]]
    assert after[:3] == [('search exhausted', 180.0), ('turned around', 180.0),
                         ('found hole', 0.0)]
    assert result['figures']['full_searches'] == 2     # -x, then +x


def staged_maze(staged_radius_m: float, refuse=None):
    # Layer 2 (SS+) takes +x; its hole and those below lie 14 mm off where the peg lands on
    # it. A false bearing 2 mm the other way ends +x's probe "key blocked"; the key turns,
    # and the -x search from there reaches the hole, whose slot refuses -x: a true probe.
    holes = {layer: (-0.014, 0.0) for layer in range(2, 7)}
    options = dict(holes=holes, false_bearing=((0.002, 0.0), 0.0015, +1), refuse=refuse)
    run, records = run_maze('C,SS+,C,SS-,DS,C', bearing_time_s=0.01, probe_radius_m=0.002,
                            search_range_m=0.02, full_search_pitch_m=0.002,
                            staged_radius_m=staged_radius_m, peg_options=options)
    at_2 = [r for r in records if r.values.get('depth') == 1]
    blocked = [k for k, r in enumerate(at_2) if r.event == 'key blocked over a hole']
    assert len(blocked) == 2
    later = at_2[blocked[1] + 1:]
    after = [(r.event, r.values['key_yaw_deg']) for r in later
             if r.event in ('search exhausted', 'turned around', 'found hole')]
    return run.result(), after, [r.time for r in later if r.event == 'search exhausted']


@pytest.mark.parametrize('staged_radius_m', [0.008, 0.0])
def test_both_ways_probed_below_a_c_layer_are_searched_in_full_by_stages(staged_radius_m):
    # Which probe was false nothing tells. Staged (8 mm): -x, the later way, in full to 8 mm,
    # then the key turns and +x to 8 mm; then +x on to the range, from where it stopped,
    # with no turn: the hole, 11-17 mm off, takes the key. Unstaged (0): -x in full to the
    # range, then +x. On the plant a whole wrong-way search can push the layer below away
    # (seed 5005); the staged one turns to the other way after a quarter of the area.
    result, after, _ = staged_maze(staged_radius_m)
    assert result['outcome'] == 'assembled', result
    if staged_radius_m:
        assert after[:4] == [('search exhausted', 180.0), ('turned around', 180.0),
                             ('search exhausted', 0.0), ('found hole', 0.0)]
        assert result['figures']['staged_searches'] == 1
    else:
        assert after[:3] == [('search exhausted', 180.0), ('turned around', 180.0),
                             ('found hole', 0.0)]
        assert result['figures']['staged_searches'] == 0
    assert result['figures']['full_searches'] == 2


def test_a_staged_search_in_full_that_finds_nothing_fails_after_both_ways_in_full():
    # As above, but layer 2 refuses +x too: each way to 8 mm, +x on to the range, the key
    # turned, -x on to the range from where it stopped; then the run fails, naming the layer.
    result, after, exhausted = staged_maze(0.008, refuse=(2, +1, math.inf))
    assert result['outcome'] == 'failed', result
    assert 'no hole found on layer 2 with the key either way' in result['reason']
    assert after == [('search exhausted', 180.0), ('turned around', 180.0),
                     ('search exhausted', 0.0), ('search exhausted', 0.0),
                     ('turned around', 0.0), ('search exhausted', 180.0)]
    assert result['figures']['staged_searches'] == 1
    # The second stage goes on where the first stopped: the spiral's arc from 8 to 20 mm
    # (about 17.6 s at 30 mm/s and a 2 mm pitch), not the whole (20.9 s) again.
    whole_s = math.pi * 0.02 ** 2 / 0.002 / FAST['spiral_speed_m_s']
    assert exhausted[2] - exhausted[1] < 0.9 * whole_s
    assert exhausted[3] - exhausted[2] < 0.9 * whole_s + 3.0        # a turn of ~2 s
