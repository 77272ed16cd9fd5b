"""The forward clutch: the fixture's physics and the automaton on synthetic traces."""

import math

import numpy as np
import pytest

from adept_common.params import ParamError
from adept_sim.fixtures import forward_clutch as clutch
from assembly_supervisor.assemblies.forward_clutch import (ASSEMBLY, ClutchKnowledge,
                                                           ClutchParams, controller_settings)
from assembly_supervisor.automaton import Sense

pytestmark = pytest.mark.unit


# --- the task and its variants ------------------------------------------------------------
def test_tasks_are_seeded_within_the_bore_and_round_trip():
    task = clutch.FIXTURE.task(7)
    assert task == clutch.FIXTURE.task(7) and task != clutch.FIXTURE.task(8)
    assert task.rings == 5 and not task.worn
    assert all(math.hypot(*o) <= clutch.MAX_SHIFT_M for o in task.ring_offsets)
    assert all(0.0 <= yaw < clutch.PITCH_RAD for yaw in task.ring_yaws)
    assert clutch.ClutchTask.from_json(task.to_json()) == task
    worn = clutch.FIXTURE.task(7, worn=True, max_eccentricity_m=0.0005)
    assert worn.worn and all(math.hypot(*o) <= 0.0005 for o in worn.ring_offsets)
    with pytest.raises(ParamError, match='max_eccentricity_m must lie in'):
        clutch.FIXTURE.params.create(max_eccentricity_m=-0.001)


def test_the_spline_has_the_stated_clearances():
    # Ring tooth tips 0.23 mm outside the hub core; at that radius the gap between two ring
    # teeth is the hub tooth plus twice 0.23 mm.
    assert clutch.RING_TIP_RADIUS_M - clutch.R_ROOT_M == pytest.approx(0.23e-3)
    gap = clutch.RING_TIP_RADIUS_M * clutch.PITCH_RAD - clutch.RING_TOOTH_WIDTH_M
    assert gap - clutch.HUB_TOOTH_WIDTH_M == pytest.approx(2 * 0.23e-3)
    assert len(clutch.HUB.shapes) == 2 + clutch.N_TEETH


# --- the automaton on synthetic traces ------------------------------------------------------
class FakeClutch:
    """The hub's height: it drops one ring each time `drops` says so; torque as scripted."""

    def __init__(self, knowledge, drops=(), torque=lambda t: 0.0) -> None:
        self.k = knowledge
        self.drops = list(drops)
        self.torque = torque
        self.z = knowledge.top_z + 0.01

    def sense(self, t, command):
        floor = self.k.top_z
        passed = sum(1 for d in self.drops if t >= d)
        floor = self.k.ring_bottom_z(passed) - 0.0008 if passed else self.k.top_z
        target = command.pose[2]
        self.z = max(floor, min(self.z, target) if target < self.z else target)
        fz = 20.0 if self.z <= floor + 1e-9 else 0.0
        pose = np.array([command.pose[0], command.pose[1], self.z, command.pose[3]])
        return Sense(t, pose, np.array([0.0, 0.0, fz, self.torque(t)]))


def drive(fake, params, seconds=40.0):
    run = ASSEMBLY.run(clutch.FIXTURE.task(0), params)
    sense = Sense(0.0, np.array([0.45, 0.30, fake.z, 1.57]), np.zeros(4))
    run.start(sense)
    t, records = 0.0, []
    while not run.finished and t < seconds:
        command, new = run.tick(sense)
        records += new
        t += 1e-3
        sense = fake.sense(t, command)
    return run, records


def knowledge():
    return ClutchKnowledge.from_task(clutch.FIXTURE.task(0))


def test_rings_passed_one_by_one_to_release_and_done():
    fake = FakeClutch(knowledge(), drops=(1.0, 1.5, 2.0, 2.5, 3.0, 3.5))
    run, records = drive(fake, ClutchParams.create())
    result = run.result()
    assert result['outcome'] == 'assembled', result
    assert [r.target for r in records] == ['SEARCH', 'RELEASE', 'DONE']
    figures = result['figures']
    assert figures['rings_passed'] == 5 and list(figures['ring_passed_at_s']) == list('12345')
    times = list(figures['ring_passed_at_s'].values())
    assert times == sorted(times) and figures['insertion_time_s'] >= times[-1]
    assert result['rcc'] == 'compliant' and result['strategy'] == 'improved'


def test_a_jam_past_the_torque_limit_fails_with_the_rings_passed():
    fake = FakeClutch(knowledge(), drops=(1.0, 1.5), torque=lambda t: 6.0 if t > 2.0 else 0.0)
    run, records = drive(fake, ClutchParams.create(jam_time_s=0.5))
    result = run.result()
    assert result['outcome'] == 'failed'
    assert result['reason'] == 'jammed: flange torque above 4.2 N m for 0.5 s, 2 of 5 rings ' \
                               'passed'
    assert records[-1].event == 'jammed' and records[-1].values['rings_passed'] == 2


def test_a_search_that_finds_nothing_repeats_its_pattern_then_times_out():
    fake = FakeClutch(knowledge())
    run, _ = drive(fake, ClutchParams.create(search_timeout_s=25.0, strategy='basic'))
    result = run.result()
    assert result['reason'] == 'timeout: 25 s, 0 of 5 rings passed'
    # A basic spiral of 2.5 mm at pitch 0.2 mm and 6 mm/s takes ~16 s: it started again.
    assert result['figures']['search_cycles'] >= 1


def test_strategies_and_controllers_set_their_gains():
    basic = controller_settings(ClutchParams.create(strategy='basic'))
    improved = controller_settings(ClutchParams.create())
    assert improved['k_vir'][3] > basic['k_vir'][3]
    assert improved['max_wrench'][3] > basic['max_wrench'][3]
    assert basic['k_vir'][2] == 600.0                            # the soft z spring
    ifc = controller_settings(ClutchParams.create(controller='ifc'))
    assert ifc['k_vir'][0] > improved['k_vir'][0]                # stiffer x-y under IFC
    for bad, message in [({'spiral_pitch_m': -0.001}, 'spiral_pitch_m must lie in'),
                         ({'strategy': 'magic'}, 'strategy must be one of basic, improved')]:
        with pytest.raises(ParamError, match=message):
            ClutchParams.create(**bad)
