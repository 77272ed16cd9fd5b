"""The peg-in-hole task generator, the holed layers and the stamped attractor track."""

import math

import numpy as np
import pybullet as pb
import pytest

from adept_nac.admittance import ForceOverride
from adept_nac.attractor import AttractorTrack
from adept_sim.fixtures.geometry import holed_plate_pieces
from adept_sim.fixtures.layers import (CONTAINER_INNER_M, hole_positions, LAYER_SIZE_M,
                                       MAX_ECCENTRICITY_M, PEG_DIAMETER_M, solvable, TaskError)
from adept_sim.fixtures.peg_in_hole import build_peg_in_hole, peg_in_hole_task, PegInHoleTask

pytestmark = pytest.mark.unit


def polygon_area(points) -> float:
    x, y = np.array(points).T
    return 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))


@pytest.mark.parametrize('seed', range(12))
def test_task_holes_bounded_and_reachable(seed):
    task = peg_in_hole_task(seed)
    assert task.layers == 6
    # The physical set (thesis 5.6.1): three 58 mm and three 74 mm layers.
    assert sorted(task.hole_diameters) == [0.058] * 3 + [0.074] * 3
    offsets = np.array(task.hole_offsets)
    assert np.all(np.abs(offsets) <= MAX_ECCENTRICITY_M)
    for offset, diameter in zip(offsets, task.hole_diameters):
        # The hole stays inside its layer.
        assert np.all(np.abs(offset) + diameter / 2 < np.array(LAYER_SIZE_M) / 2)
    room = (np.array(CONTAINER_INNER_M) - np.array(LAYER_SIZE_M)) / 2
    assert np.all(np.abs(np.array(task.layer_shifts)) < room)     # inside the container
    centre = np.array(task.container_centre)
    for k in range(2, task.layers + 1):
        hole = task.hole_position(k)
        for i in range(1, k):
            # Layer i can slide so that its hole lets the peg reach hole k.
            clearance = task.clearance(i)
            assert np.all(np.abs(hole - centre - offsets[i - 1]) <= room + clearance)


def test_thesis_draw_uses_the_whole_eccentricity_range_and_every_order():
    tasks = [peg_in_hole_task(seed) for seed in range(200, 260)]
    offsets = np.abs(np.concatenate([t.hole_offsets for t in tasks]))
    # Holes anywhere the layers allow, not only near the centre or near each other.
    assert offsets.max() > 0.038 and np.mean(offsets > 0.025) > 0.15
    shifts = np.abs(np.concatenate([t.layer_shifts for t in tasks]))
    assert shifts.max() > 0.011                   # layers rest anywhere in the play
    gaps = [np.abs(np.subtract(t.hole_offsets[k], t.hole_offsets[k - 1])).max()
            for t in tasks for k in range(1, 6)]
    assert max(gaps) > 0.020                      # beyond release 0.2's ~12 mm rule
    assert len({t.hole_diameters for t in tasks}) > 10   # the order is drawn
    assert all(solvable(t) for t in tasks)


def test_any_draw_includes_unreachable_configurations_and_near_is_release_0_2():
    drawn = [peg_in_hole_task(seed, draw='any') for seed in range(20)]
    assert not all(solvable(t) for t in drawn)
    near = peg_in_hole_task(3, draw='near')
    assert near.layer_shifts != peg_in_hole_task(3).layer_shifts
    assert np.all(np.abs(near.layer_shifts) <= 0.008)


def test_corner_case_puts_layer_2_and_its_hole_in_a_corner():
    task = peg_in_hole_task(5, case='corner')
    eccentricity = np.abs(task.hole_position(2) - np.array(task.container_centre))
    room = (np.array(CONTAINER_INNER_M) - np.array(LAYER_SIZE_M)) / 2
    # Layer 2 rests in a corner, its hole as far toward it as the layer allows.
    assert np.all(np.abs(task.layer_shifts[1]) > room - 0.003)
    assert np.all(eccentricity > 0.050)
    assert np.all(np.sign(task.hole_offsets[0]) == np.sign(task.hole_offsets[1]))
    assert solvable(task)


def test_explicit_offsets_override_the_draw_and_are_checked():
    offsets = [0.01, -0.02] * 6
    task = peg_in_hole_task(2, hole_offsets=offsets)
    assert task.hole_offsets == ((0.01, -0.02),) * 6
    with pytest.raises(TaskError, match='2 values'):
        peg_in_hole_task(2, hole_offsets=[0.01, 0.02, 0.03])
    with pytest.raises(TaskError, match='leaves the layer'):
        peg_in_hole_task(2, hole_diameters=[0.074], hole_offsets=[0.0425, 0.0] * 6)


def test_task_is_a_function_of_its_seed_and_round_trips():
    assert peg_in_hole_task(7) == peg_in_hole_task(7)
    assert peg_in_hole_task(7) != peg_in_hole_task(8)
    task = peg_in_hole_task(7, layers=3, hole_diameters=[0.074])
    assert task.hole_diameters == (0.074,) * 3
    again = PegInHoleTask.from_json(task.to_json())
    assert again == task
    approach = task.approach_point()
    assert np.linalg.norm(approach - task.hole_position(1)) \
        > task.hole_diameters[0] / 2 + PEG_DIAMETER_M / 2


@pytest.mark.parametrize('kwargs, message', [
    (dict(layers=0), 'layers must be 1..6'),
    (dict(layers=7), 'layers must be 1..6'),
    (dict(hole_diameters=[0.05]), 'does not fit'),
    (dict(hole_diameters=[0.058, 0.074]), 'needs 1 or 6 values'),
    (dict(draw='random'), 'draw must be one of'),
    (dict(case='edge'), 'case must be one of'),
    (dict(case='corner', layers=1), 'at least 2 layers'),
])
def test_task_refuses_bad_variants(kwargs, message):
    with pytest.raises(TaskError, match=message):
        peg_in_hole_task(1, **kwargs)
    with pytest.raises(TaskError, match='not a peg-in-hole task'):
        PegInHoleTask.from_json('{"seed": 1}')


def test_holed_plate_pieces_tile_the_plate_minus_the_hole():
    size, radius, centre = (0.16, 0.17), 0.029, (0.03, -0.02)
    pieces = holed_plate_pieces(size, 0.011, centre, radius, margin=0.0, pieces=64)
    area = sum(polygon_area([v[:2] for v in piece[:len(piece) // 2]]) for piece in pieces)
    assert area == pytest.approx(size[0] * size[1] - math.pi * radius ** 2, rel=2e-3)
    for piece in pieces:
        ring = np.array([v[:2] for v in piece[:len(piece) // 2]])
        # Convex: every turn has the same sign.
        edges = np.diff(np.vstack([ring, ring[:1]]), axis=0)
        cross = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
        assert np.all(cross >= -1e-12) or np.all(cross <= 1e-12)
        # No vertex inside the hole.
        assert np.all(np.linalg.norm(ring - centre, axis=1) >= radius - 1e-9)


def test_layers_stack_and_stay_put(make_world):
    task = peg_in_hole_task(4)
    world = make_world()
    fixture = build_peg_in_hole(world, task)
    world.set_brake(True)
    for _ in range(1000):
        world.step(np.zeros(4))
    for i, (x, y, z, yaw) in enumerate(fixture.layer_poses(world.client), start=1):
        assert z == pytest.approx(task.layer_top_z(i) - 0.0055, abs=3e-4)
        np.testing.assert_allclose([x, y], task.layer_centre(i), atol=5e-4)
    for i, hole in enumerate(hole_positions(fixture, world.client), start=1):
        np.testing.assert_allclose(hole, task.hole_position(i), atol=1e-3)
    # Only the peg meets the fixture: the robot's other links pass through it.
    assert world.part_collision[0] & 4


def test_peg_rests_on_a_layer_and_passes_its_hole(make_world, model):
    task = peg_in_hole_task(4, layers=2, hole_diameters=[0.074])
    results = {}
    for name, xy in (('hole', task.hole_position(1)), ('layer', task.approach_point())):
        world = make_world()
        build_peg_in_hole(world, task)
        q = model.inverse_kinematics(np.array([xy[0], xy[1], task.layer_top_z(1) + 0.004,
                                               0.0]))
        world.reset(q)
        # Zero effort: the 51 N gravity load on J3 overcomes its friction and drops the peg.
        for _ in range(600):
            world.step(np.zeros(4))
        results[name] = world.link_pose('tcp')[0][2]
        contacts = pb.getContactPoints(bodyA=world.robot, physicsClientId=world.client)
        results[name + '_contacts'] = len(contacts)
    assert results['layer'] == pytest.approx(task.layer_top_z(1), abs=5e-4)
    assert results['layer_contacts'] > 0
    assert results['hole'] < task.layer_top_z(1) - 0.005


def test_attractor_track_applies_stamps_and_extrapolates():
    track = AttractorTrack()
    track.hold([0.0, 0.0, 0.2, 0.0], 0)
    track.push(5_000_000, 'pose', np.array([0.1, 0.0, 0.2, 0.0]))
    track.push(5_000_000, 'velocity', np.array([0.01, 0.0, 0.0, 0.0]))
    track.push(5_000_000, 'force', ForceOverride(np.array([0, 0, 1, 0], bool),
                                                 np.array([0, 0, -20.0, 0])))
    pose, velocity, override = track.at(4_000_000)
    np.testing.assert_allclose(pose, [0.0, 0.0, 0.2, 0.0])
    assert not override.selection.any()
    pose, velocity, override = track.at(15_000_000)
    np.testing.assert_allclose(pose, [0.1 + 0.01 * 0.010, 0.0, 0.2, 0.0])
    assert override.wrench[2] == -20.0
    # A new velocity alone re-bases: no jump.
    track.push(15_000_000, 'velocity', np.zeros(4), now_ns=15_000_000)
    np.testing.assert_allclose(track.at(20_000_000)[0], pose)
    track.push(1_000_000, 'pose', np.zeros(4), now_ns=20_000_000)
    assert track.late == 1
