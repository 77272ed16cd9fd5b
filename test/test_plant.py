"""The simulated plant shows the configured non-idealities (thesis ch. 3)."""

import copy
import math

import numpy as np
import pytest
import yaml

from adept_common.resources import share_file
from adept_nac.control import JointPd, motor_correction, PdGains
from adept_sim.plant import MotorCurve, plant_from_dict, PlantConfigError

pytestmark = pytest.mark.closed_loop

DT = 1e-3
POSE_90 = [0.0, math.pi / 2, -0.1, 0.0]
SWEEP_GAINS = dict(kp=[6000.0, 3000.0, 40000.0, 60.0], kd=[390.0, 160.0, 1700.0, 1.4],
                   ki=[0.0] * 4, integral_limit=[0.0] * 4)


def plant_dict():
    return yaml.safe_load(share_file('config/plant.yaml').read_text())


def frictionless(plant, *, windup: bool = False, offset: bool = False):
    """The plant without friction (without J2's wind-up and the amplifiers' offset unless
    asked for)."""
    data = plant_dict()
    data['friction'] = {k: ([1.0] * 4 if k == 'stribeck_velocity' else [0.0] * 4)
                        for k in data['friction']}
    if not windup:
        data['windup_j2_nm_per_rad'] = 0.0
    if not offset:
        data['output_offset'] = [0.0] * 4
    return plant_from_dict(data)


def actuator_pd(world, ident, *, target, max_velocity, steps):
    """PD in actuator coordinates with gravity feed-forward; returns motor outputs, psi."""
    coupling = world.coupling
    pd = JointPd(PdGains.create(max_velocity=max_velocity, **SWEEP_GAINS), DT)
    state = world.arm_state()
    pd.reset(coupling.actuator_positions(state.position))
    pd.set_target(np.asarray(target, float))
    outputs, positions = [], []
    for _ in range(steps):
        state = world.arm_state()
        psi = coupling.actuator_positions(state.position)
        effort = pd.update(psi, coupling.actuator_positions(state.velocity)) \
            + ident.gravity_load
        world.step(motor_correction(effort, ident))
        outputs.append(world.last_output.copy())
        positions.append(psi)
    return np.array(outputs), np.array(positions)


def test_motor_curve_is_odd_and_extrapolates():
    curve = MotorCurve((0.0, 3.0, 4.0), (0.0, 0.0, 1.0))
    assert curve(2.0) == 0.0
    assert curve(10.0) == pytest.approx(7.0)
    assert curve(-10.0) == pytest.approx(-7.0)


@pytest.mark.parametrize('edit, message', [
    (lambda d: d['friction'].update(coulomb=[1.0, 2.0]), "'coulomb' needs 4 values"),
    (lambda d: d['friction'].update(static=[0.0] * 4), 'static friction must be at least'),
    (lambda d: d['friction'].update(viscous=[float('nan')] * 4), "'viscous' must be finite"),
    (lambda d: d['motor_output']['motor1'].update(command=[0.0, -1.0, 4.0]), 'increasing'),
    (lambda d: d.pop('rcc'), "missing key 'rcc'"),
    (lambda d: d.update(windup_j2_nm_per_rad=-0.2), 'windup_j2_nm_per_rad must be a number'),
    (lambda d: d.update(output_offset=[0.0, 0.0, float('inf'), 0.0]),
     "'output_offset' must be finite"),
])
def test_bad_plant_files_are_refused(edit, message):
    data = copy.deepcopy(plant_dict())
    edit(data)
    with pytest.raises(PlantConfigError, match=message):
        plant_from_dict(data)


@pytest.mark.parametrize('speed', [0.05, 0.3])
def test_joint1_sweep_shows_the_configured_friction(make_world, plant, ident, speed):
    world = make_world(q=[-1.5, math.pi / 2, -0.1, 0.0])
    steps = int(1.5 / speed / DT)
    outputs, _ = actuator_pd(world, ident, target=[1.5, math.pi / 2, -0.1, 0.0],
                             max_velocity=[speed, 1.0, 0.2, 3.0], steps=steps)
    steady = outputs[steps // 3: -steps // 10, 0]
    expected = plant.friction.limit(np.array([speed, 0, 0, 0]))[0]
    assert np.mean(steady) == pytest.approx(expected, rel=0.05)


def test_joint3_sweeps_separate_gravity_and_friction(make_world, plant, ident):
    speed = 0.02
    results = {}
    for direction, (start, end) in {'up': (-0.18, -0.02), 'down': (-0.02, -0.18)}.items():
        world = make_world(q=[0.0, math.pi / 2, start, 0.0])
        steps = int(abs(end - start) / speed / DT)
        outputs, _ = actuator_pd(world, ident, target=[0.0, math.pi / 2, end, 0.0],
                                 max_velocity=[1.0, 1.0, speed, 3.0], steps=steps)
        results[direction] = np.mean(outputs[steps // 3: -steps // 10, 2])
    gravity = (results['up'] + results['down']) / 2
    friction = (results['up'] - results['down']) / 2
    assert gravity == pytest.approx(plant.gravity_load_j3_n, rel=0.05)
    assert friction == pytest.approx(plant.friction.limit(np.array([0, 0, speed, 0]))[2],
                                     rel=0.05)


def acceleration(world, command, joint, steps=20):
    start = world.arm_state().velocity[joint]
    for _ in range(steps):
        world.step(np.asarray(command, float))
    return (world.arm_state().velocity[joint] - start) / (steps * DT)


def test_dead_bands_appear_in_the_effort_to_motion_relation(make_world, plant, model, ident):
    h = model.inertia(np.array(POSE_90))
    hold = motor_correction(ident.gravity_load, ident)   # motors 3 and 4 hold z and the bolt
    for joint, dead_band in ((0, 3.0), (1, 2.0)):
        inside = hold.copy()
        inside[joint] = 0.9 * dead_band
        world = make_world(frictionless(plant), q=POSE_90)
        assert acceleration(world, inside, joint) == pytest.approx(0.0, abs=1e-3)
        outside = inside.copy()
        outside[joint] = dead_band + 4.0
        world = make_world(frictionless(plant), q=POSE_90)
        net = np.zeros(4)
        net[joint] = 4.0                   # command minus the dead band; the other joints free
        expected = np.linalg.solve(h, net)[joint]
        assert acceleration(world, outside, joint) == pytest.approx(expected, rel=0.05)


def expected_acceleration(world, h, output):
    """H(q)^-1 times the joint efforts of these motor outputs and the J3 gravity load."""
    efforts = world.coupling.joint_efforts(np.asarray(output, float))
    efforts[2] -= world.plant.gravity_load_j3_n
    return np.linalg.solve(h, efforts)


def test_motor3_rotor_turns_with_the_nut_travel_not_with_z(make_world, plant, model, ident):
    """A motor-4 torque: the rotor holds the nut back, so z is dragged down the screw.

    With the rotor geared to z (the multibody as built, without the rotor's efforts) z
    would not move.
    """
    h = model.inertia(np.array(POSE_90))
    world = make_world(frictionless(plant), q=POSE_90)
    command = motor_correction(ident.gravity_load, ident)    # motors 3 and 4 hold ...
    command[3] += 0.1                                        # ... and motor 4 turns
    world.step(command)              # the rotor's efforts use the accelerations a step back
    start = world.arm_state().velocity
    for _ in range(20):
        world.step(command)
    measured = (world.arm_state().velocity - start) / (20 * DT)
    expected = expected_acceleration(world, h, world.last_output)
    assert abs(expected[3]) > 5.0
    assert measured[3] == pytest.approx(expected[3], rel=0.03)
    # z follows the bolt's turn by the rotor's share of J3's inertia (a nut held fast: L).
    assert expected[2] / expected[3] > 0.3 * world.coupling.lead_m_per_rad
    assert measured[2] == pytest.approx(expected[2], rel=0.05)


def test_the_rotor_correction_converges(model):
    """The explicit rotor efforts act one substep late: their loop gain must stay below 1."""
    h_true = model.inertia(np.array(POSE_90))
    lead = model.coupling.lead_m_per_rad
    i_r = model.rotor_inertia_kgm2
    delta = np.zeros((4, 4))                  # M_true - M_sim: the sim's rotor geared to z
    delta[2, 3] = delta[3, 2] = -i_r / lead
    delta[3, 3] = i_r
    gain = np.linalg.solve(h_true - delta, -delta)
    assert max(abs(np.linalg.eigvals(gain))) < 0.3


def test_joint3_output_is_the_command_over_0_75(make_world, plant, model):
    world = make_world(frictionless(plant), q=POSE_90)
    command = [0.0, 0.0, 60.0, 0.0]
    measured = acceleration(world, command, 2)
    assert world.last_output[2] == pytest.approx(60.0 / 0.75)
    # (80 N - 51 N) / 18 kg, and a little less: the nut's push also turns the free bolt.
    expected = expected_acceleration(world, model.inertia(np.array(POSE_90)), [0, 0, 80, 0])
    assert measured == pytest.approx(expected[2], rel=0.03)


def test_motor3s_offset_is_there_while_powered_and_gone_with_the_power(make_world, plant,
                                                                       model):
    """The sweeps' 53.5 N against the power-off 51 N (thesis 3.2): motor 3 gives 2.5 N less."""
    offset = plant.output_offset[2]
    assert offset < -1.0
    h = model.inertia(np.array(POSE_90))
    world = make_world(frictionless(plant, offset=True), q=POSE_90)
    hold = [0.0, 0.0, plant.gravity_load_j3_n * 0.75, 0.0]      # the curve's 51 N
    measured = acceleration(world, hold, 2)
    assert world.last_output[2] == pytest.approx(plant.gravity_load_j3_n + offset)
    assert measured == pytest.approx(expected_acceleration(world, h, world.last_output)[2],
                                     rel=0.05)
    assert measured < 0.0
    world.set_motor_power(False)
    assert acceleration(world, hold, 2) == pytest.approx(
        expected_acceleration(world, h, np.zeros(4))[2], rel=0.05)
    assert np.all(world.last_output == 0.0)
    world.reset(POSE_90)
    assert world.powered


def test_turning_joint4_with_joint3_held_moves_z_by_the_screw_lead(make_world, ident):
    world = make_world(q=[0.0, math.pi / 2, -0.15, -3.0])
    z_start = world.arm_state().position[2]
    psi = world.coupling.actuator_positions(world.arm_state().position)
    target = psi + np.array([0.0, 0.0, 0.0, 2 * math.pi])
    actuator_pd(world, ident, target=target, max_velocity=[1.0, 1.0, 0.2, 3.0], steps=3500)
    state = world.arm_state()
    lead = world.coupling.lead_m_per_rad * 2 * math.pi
    assert state.position[3] - (-3.0) == pytest.approx(2 * math.pi, abs=0.01)
    assert state.position[2] - z_start == pytest.approx(lead, rel=0.02)


def test_the_brake_holds_the_arm_with_zero_effort(make_world):
    world = make_world(q=POSE_90)
    world.set_brake(True)
    for _ in range(500):
        world.step(np.array([30.0, -30.0, 0.0, 4.0]))
    assert np.all(world.last_output == 0.0)
    np.testing.assert_allclose(world.arm_state().position, POSE_90, atol=1e-4)


def test_the_j2_wind_up_pulls_toward_mid_range(make_world, plant):
    """Thesis 3.2: a spring-like torque on J2, 0 mid-range, against the displacement."""
    world = make_world(plant_params=frictionless(plant, windup=True), q=[0.0, 1.0, -0.1, 0.0])
    assert world.plant.windup_j2_nm(1.0) == pytest.approx(-world.plant.windup_j2_nm_per_rad)
    assert world.plant.windup_j2_nm_per_rad > 0.0
    world.set_brake(False)
    for _ in range(200):
        world.step(np.array([0.0, 0.0, 51.0 * 0.75, 0.0]))
    assert world.arm_state().velocity[1] < 0.0          # frictionless: it winds back
