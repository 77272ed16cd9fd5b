"""The sun gear: task and variants, the automaton on synthetic traces (unit), the mesh physics
with the sun in the gripper (closed loop)."""

import math

import numpy as np
import pytest

from adept_common.params import ParamError
from adept_common.robot import HOME_Q
from adept_nac.admittance import default_gains
from adept_sim.fixtures import sun_gear as sg
from assembly_rigs.closed_loop import ClosedLoop
from assembly_supervisor.assemblies.sun_gear import ASSEMBLY, SunGearParams
from assembly_supervisor.automaton import Sense


@pytest.mark.unit
def test_tasks_couple_the_planets_with_the_ring_and_round_trip():
    ring = sg.FIXTURE.task(4)
    assert ring.confining_ring and len(set(ring.planet_yaws)) == 1   # one common rotation
    free = sg.FIXTURE.task(4, confining_ring=False)
    assert not free.confining_ring and len(set(free.planet_yaws)) == 3
    assert all(0.0 <= y < sg.PLANET_PITCH_RAD for y in free.planet_yaws)
    assert sg.SunGearTask.from_json(ring.to_json()) == ring
    assert sg.FIXTURE.task(4) == ring and sg.FIXTURE.task(5) != ring


@pytest.mark.unit
def test_bad_parameters_are_refused_with_the_reason():
    for values, message in [({'strategy': 'luck'}, 'strategy must be one of auto, hunting'),
                            ({'flange_torque_limit_nm': 5.0}, 'controller_torque_limit_nm '
                             'must exceed flange_torque_limit_nm'),
                            ({'spiral_pitch_m': -1.0}, 'spiral_pitch_m must lie in'),
                            ({'insert_depth_m': 0.012, 'press_depth_m': 0.01},
                             'insert_depth_m must be above press_depth_m')]:
        with pytest.raises(ParamError, match=message):
            SunGearParams.create(**values)


class FakeGears:
    """The sun over the planets: it rests on them until the scripted engagement time; after
    it, a clockwise move lets it descend (5 mm/s) with its attractor; a scripted torque (the
    planets resisting a turn)."""

    def __init__(self, task, engage_at=None, torque=lambda t, yaw: 0.0) -> None:
        self.task = task
        self.engage_at = engage_at
        self.torque = torque
        self.z = task.top_z + 0.01
        self.yaw = None
        self.meshing = False
        self.last = None

    def sense(self, t, command):
        yaw = command.pose[3]
        clockwise = self.yaw is not None and yaw < self.yaw - 1e-12
        self.yaw = yaw
        if self.engage_at is not None and t >= self.engage_at and clockwise:
            self.meshing = True
        floor = self.task.floor_z if self.meshing else self.task.top_z
        target = max(floor, command.pose[2])
        self.z = max(target, self.z - 0.005e-3) if target < self.z else target
        fz = 15.0 if not self.meshing and self.z <= floor + 1e-9 else 0.0
        pose = np.array([command.pose[0], command.pose[1], self.z, yaw])
        self.last = Sense(t, pose, np.array([0.0, 0.0, fz, self.torque(t, yaw)]))
        return self.last


def drive(fake, params, seconds=40.0):
    run = ASSEMBLY.run(fake.task, params)
    sense = Sense(0.0, np.array([*fake.task.carrier_xy, fake.z, math.pi / 2]), np.zeros(4))
    run.start(sense)
    t, records, yaws = 0.0, [], []
    while not run.finished and t < seconds:
        command, new = run.tick(sense)
        records += new
        yaws.append((run.state, command.pose[3]))
        t += 1e-3
        sense = fake.sense(t, command)
    return run, records, yaws


@pytest.mark.unit
def test_the_hunt_goes_clockwise_one_pitch_then_back_two_until_engaged():
    task = sg.FIXTURE.task(0)
    run, records, yaws = drive(FakeGears(task, engage_at=8.0), SunGearParams.create())
    result = run.result()
    assert result['outcome'] == 'assembled', result
    assert [r.target for r in records] == ['HUNT', 'INSERT', 'RELEASE', 'DONE']
    hunt = np.array([y for state, y in yaws if state == 'HUNT'])
    start = hunt[0]
    assert hunt.min() == pytest.approx(start - sg.SUN_PITCH_RAD, abs=0.01)   # CW one pitch
    assert (hunt - start).max() > 0.9 * sg.SUN_PITCH_RAD                     # then CCW two
    assert result['figures']['hunts'] >= 1 and result['figures']['strategy_used'] == 'hunting'
    engaged = next(r for r in records if r.event == 'engaged')
    assert engaged.values['depth'] >= SunGearParams().engage_drop_m - 1e-6


@pytest.mark.unit
def test_without_the_ring_the_trivial_strategy_turns_and_presses():
    task = sg.FIXTURE.task(0, confining_ring=False)
    run, records, yaws = drive(FakeGears(task, engage_at=1.0), SunGearParams.create())
    assert run.result()['outcome'] == 'assembled'
    assert run.result()['figures']['strategy_used'] == 'trivial'
    turning = [y for state, y in yaws if state == 'HUNT']
    assert np.all(np.diff(turning) <= 1e-12)                    # clockwise only, no hunt


@pytest.mark.unit
def test_a_wind_up_past_the_flange_limit_is_a_jam_and_the_torque_is_released():
    task = sg.FIXTURE.task(0)
    wind = FakeGears(task, torque=lambda t, yaw: 0.4 * max(0.0, t - 3.0))
    run, records, _ = drive(wind, SunGearParams.create())
    result = run.result()
    assert result['outcome'] == 'jammed' and not result['success']
    assert result['reason'].startswith('jammed: flange torque 1.0')
    assert 'above the 1 N m limit' in result['reason'] and result['figures']['jams'] == 1
    # The robot holds where it was at the jam, its attractor on its own yaw: no wind-up left.
    final, _ = run.tick(Sense(99.0, np.array([0.45, 0.3, 0.15, 1.2]), np.zeros(4)))
    assert final.enabled and final.pose[3] == pytest.approx(wind.last.pose[3])
    assert not final.velocity.any()


@pytest.mark.unit
def test_with_jam_recovery_a_rising_torque_backs_off_and_the_hunt_resumes():
    task = sg.FIXTURE.task(0)

    def torque(t, yaw):                 # resists a turn once, between 3 and 3.8 s
        return 0.8 if 3.0 < t < 3.8 else 0.0
    run, records, _ = drive(FakeGears(task, engage_at=12.0, torque=torque),
                            SunGearParams.create(jam_recovery=True))
    result = run.result()
    assert result['outcome'] == 'assembled', result
    targets = [r.target for r in records]
    assert targets[:4] == ['HUNT', 'RECOVER', 'HUNT', 'INSERT']
    assert result['figures']['recoveries'] == 1 and result['figures']['jams'] == 1


@pytest.mark.unit
def test_no_progress_for_the_set_time_is_a_jam():
    task = sg.FIXTURE.task(0)
    run, _, _ = drive(FakeGears(task), SunGearParams.create(no_progress_s=5.0))
    assert run.result()['outcome'] == 'jammed'
    assert run.result()['reason'] == 'jammed: no progress for 5 s'


def press(planet_deg: float, ring: bool) -> tuple:
    """The sun pressed (18 N) on planets all turned to planet_deg: (depth m, planet turns)."""
    task = sg.SunGearTask(seed=0, planet_yaws=(math.radians(planet_deg),) * 3,
                          confining_ring=ring, carrier_xy=(0.425, 0.375), top_z=0.208)
    built = {}
    loop = ClosedLoop(mode='nac', gains=default_gains(k_vir=[2000, 2000, 600, 5],
                                                      b_vir=[150, 150, 166, 0.4]),
                      q0=HOME_Q, part=sg.SUN,
                      scene=lambda w: built.setdefault('f', sg.FIXTURE.build(w, task)))
    try:
        start = loop.model.forward_kinematics(loop.world.arm_state().position)
        for _ in range(1500):
            loop.step(start - np.array([0.0, 0.0, 0.03, 0.0]))
        tcp = loop.model.forward_kinematics(loop.world.arm_state().position)
        return task.top_z - tcp[2], [math.degrees(s[2]) for s in built['f'].planet_states()]
    finally:
        loop.close()


@pytest.mark.closed_loop
def test_an_aligned_sun_meshes_and_teeth_on_teeth_ride_on_the_tops():
    # At the home yaw a sun tooth points at every planet: a planet gap faces it at 15 deg.
    depth, _ = press(15.0, ring=True)
    assert depth > sg.FACE_WIDTH_M                       # through to the carrier floor
    depth, turns = press(0.0, ring=True)                 # tooth on tooth
    assert abs(depth) < 0.5e-3 and turns == pytest.approx([0.0] * 3, abs=0.5)


@pytest.mark.closed_loop
def test_without_the_ring_each_planet_turns_alone_with_it_they_hold_together():
    held = {}
    for planet_deg in (10.0, 19.0):                      # 5 deg off one way, 4 the other
        depth, turns = press(planet_deg, ring=False)     # a chamfer turns one planet alone
        assert depth > sg.FACE_WIDTH_M and max(turns) - min(turns) > 3.0
        held[planet_deg], turns = press(planet_deg, ring=True)   # coupled, the ring's drag:
        assert max(turns) - min(turns) < 0.2             # together,
        assert abs(turns[0] - planet_deg) < 1.0          # and held
    # 5 deg off, the sun stays on the chamfers. 4 deg off the other way it may go in: the
    # landing's lateral push moves the arm (with the quill's 10 kg, 0.5 mm) within the
    # teeth's backlash, not the planets.
    assert held[10.0] < 2e-3
