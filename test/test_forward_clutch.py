"""The forward clutch: the fixture's physics and the automaton on synthetic traces."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from adept_common.params import ParamError
from adept_sim.fixtures import forward_clutch as clutch
from assembly_supervisor.assemblies.forward_clutch import (ASSEMBLY, ClutchKnowledge,
                                                           ClutchParams, controller_settings)
from assembly_supervisor.automaton import Sense
from assembly_supervisor.behaviours import smooth_triangle, triangle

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


def drive(fake, params, seconds=40.0, watch=None):
    """Run the automaton on the fake clutch; watch(run, command) sees every tick's command."""
    run = ASSEMBLY.run(clutch.FIXTURE.task(0), params)
    sense = Sense(0.0, np.array([0.45, 0.30, fake.z, 1.57]), np.zeros(4))
    run.start(sense)
    t, records = 0.0, []
    while not run.finished and t < seconds:
        command, new = run.tick(sense)
        records += new
        if watch is not None:
            watch(run, command)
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


def search_yaw_rates(params, seconds=3.0):
    """The commanded yaw velocity of every SEARCH tick (no ring passed)."""
    rates = []

    def watch(run, command):
        if run.state == 'SEARCH':
            rates.append(command.velocity[3])

    drive(FakeClutch(knowledge()), params, seconds, watch)
    return np.array(rates)


def test_the_improved_search_with_the_rcc_locked_turns_its_yaw_at_a_bounded_acceleration():
    locked = search_yaw_rates(ClutchParams.create(rcc='locked'))
    compliant = search_yaw_rates(ClutchParams.create(rcc='compliant'))
    basic = search_yaw_rates(ClutchParams.create(rcc='locked', strategy='basic'))
    assert np.abs(locked).max() == pytest.approx(4.0)
    # Locked: 40 rad/s^2, so at most 0.04 rad/s per 1 ms tick, and it does reverse.
    assert np.abs(np.diff(locked)).max() <= 0.04 + 1e-9 and locked.min() < -3.9
    # Compliant, and the basic strategy: the triangle, reversing in one tick.
    assert np.abs(np.diff(compliant)).max() == pytest.approx(8.0)
    assert np.abs(np.diff(basic)).max() == pytest.approx(3.0)
    at_once = search_yaw_rates(ClutchParams.create(
        rcc='locked', improved_locked_yaw_reversal_accel_rad_s2=0.0))
    assert np.abs(np.diff(at_once)).max() == pytest.approx(8.0)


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


# --- the search's yaw wave ------------------------------------------------------------------
@settings(deadline=None, max_examples=40, derandomize=True)
@given(amplitude=st.floats(0.05, 3.0), rate=st.floats(0.1, 8.0), accel=st.floats(2.0, 400.0))
def test_the_yaw_wave_turns_at_its_acceleration_between_its_ends(amplitude, rate, accel):
    period = 4.0 * amplitude / rate + 4.0 * rate / accel
    dt = period / 4000
    t = np.arange(0.0, 2.0 * period, dt)
    offset, velocity = np.array([smooth_triangle(x, amplitude, rate, accel) for x in t]).T
    assert offset[0] == pytest.approx(0.0, abs=1e-9)
    assert velocity[0] == pytest.approx(min(rate, math.sqrt(2.0 * amplitude * accel)))
    assert np.all(np.abs(offset) <= amplitude + 1e-9)
    assert offset.max() == pytest.approx(amplitude, abs=1e-3 * amplitude + 1e-6)
    assert offset.min() == pytest.approx(-amplitude, abs=1e-3 * amplitude + 1e-6)
    assert np.all(np.abs(velocity) <= rate + 1e-9)
    # The velocity is the offset's derivative, and it changes at no more than accel.
    np.testing.assert_allclose(np.diff(offset) / dt, (velocity[1:] + velocity[:-1]) / 2.0,
                               atol=accel * dt + 1e-6)
    assert np.all(np.abs(np.diff(velocity)) <= accel * dt * (1 + 1e-6) + 1e-9)


def test_the_yaw_wave_without_an_acceleration_is_the_triangle():
    for x in np.linspace(0.0, 3.0, 301):
        offset, sign = triangle(4.0 * x, 1.0)
        assert smooth_triangle(x, 1.0, 4.0, 0.0) == (offset, 4.0 * sign)
    # With one, a sweep takes rate / accel longer: it slows down into each end.
    assert smooth_triangle(0.25, 1.0, 4.0, 0.0)[0] == pytest.approx(1.0)
    assert smooth_triangle(0.25, 1.0, 4.0, 40.0)[0] < 1.0
    assert smooth_triangle(0.3, 1.0, 4.0, 40.0) == pytest.approx((1.0, 0.0))
