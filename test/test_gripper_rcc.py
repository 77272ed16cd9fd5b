"""Gripper release/grasp and the lockable RCC of the simulated end-effector."""

import math

import numpy as np
import pytest

from adept_sim.world import WorldError

pytestmark = pytest.mark.unit

POSE = [0.0, math.pi / 2, -0.1, 0.0]


def hold(world, steps):
    world.set_brake(True)
    for _ in range(steps):
        world.step(np.zeros(4))


def test_released_part_falls_and_cannot_be_regrasped_away_from_the_gripper(make_world):
    world = make_world(q=POSE)
    hold(world, 50)
    weight_before = world.sensor_wrench()[2]
    world.release_part()
    part_start, _ = world.free_part_pose()
    tip, _ = world.link_pose('part')
    np.testing.assert_allclose(part_start, tip, atol=1e-9)     # released where it was held
    hold(world, 100)
    z_start, z_now = part_start[2], world.free_part_pose()[0][2]
    assert z_start - z_now == pytest.approx(0.5 * 9.81 * 0.1 ** 2, rel=0.1)   # free fall
    # the sensor no longer carries the part's weight (0.3 kg)
    assert world.sensor_wrench()[2] - weight_before == pytest.approx(0.3 * 9.81, rel=0.05)
    with pytest.raises(WorldError, match='no part within reach of the gripper'):
        world.grasp_part()
    with pytest.raises(WorldError, match='the gripper holds no part'):
        world.release_part()


def test_grasp_right_after_release_takes_the_part_back(make_world):
    world = make_world(q=POSE)
    hold(world, 20)
    world.release_part()
    world.grasp_part()                   # still in the fingers
    assert world.grasped and world.free_part is None
    with pytest.raises(WorldError, match='already holds the part'):
        world.grasp_part()


def rcc_shift(world, force):
    tip_before, _ = world.link_pose('tcp')
    world.apply_external_force(np.array(force))
    hold(world, 1500)
    world.consume_external_force()
    tip_after, _ = world.link_pose('tcp')
    return tip_after - tip_before


def test_the_free_rcc_yields_and_the_locked_rcc_does_not(make_world, plant):
    force = [20.0, 0.0, 0.0]
    locked = make_world(q=POSE)
    hold(locked, 20)
    assert abs(rcc_shift(locked, force)[0]) < 1e-4
    free = make_world(q=POSE)
    free.set_rcc_locked(False)
    hold(free, 20)
    shift = rcc_shift(free, force)[0]
    # the tip yields more than the lateral spring alone allows (the RCC also tilts)
    assert shift > force[0] / plant.rcc.lateral_stiffness_n_per_m
    assert shift < 0.02
