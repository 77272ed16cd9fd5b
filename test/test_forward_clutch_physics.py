"""The clutch's contact physics with the hub in the gripper, pressed by NAC (closed loop)."""

import numpy as np
import pybullet as pb
import pytest

from adept_common.robot import HOME_Q
from adept_nac.admittance import default_gains
from adept_sim.fixtures import forward_clutch as clutch
from assembly_rigs.closed_loop import ClosedLoop

pytestmark = pytest.mark.closed_loop

HOME_TCP = (0.425, 0.375, 0.21)          # the tool point at the home pose; its yaw is pi/2
PRESS_GAINS = default_gains(k_vir=[2000.0, 2000.0, 600.0, 5.0],
                            b_vir=[150.0, 150.0, 166.0, 0.4])


def press(*, ring_offset=(0.0, 0.0), ring_yaw=0.0, clamp=True, seconds=1.5,
          hub_turn=None) -> dict:
    """One ring 2 mm under the held hub; the attractor 30 mm below (18 N). Depth reached."""
    task = clutch.ClutchTask(seed=0, ring_offsets=(ring_offset,), ring_yaws=(ring_yaw,),
                             housing_xy=HOME_TCP[:2], top_z=HOME_TCP[2] - 0.002)
    built = {}

    def scene(world):
        built['fixture'] = clutch.ClutchFixture(world, task)
        if clamp:                             # the ring held where it is
            ring = built['fixture'].rings[0]
            for joint, value in ((0, ring_offset[0]), (1, ring_offset[1]), (2, ring_yaw)):
                pb.changeDynamics(ring, joint, jointLowerLimit=value - 1e-7,
                                  jointUpperLimit=value + 1e-7, physicsClientId=world.client)
    loop = ClosedLoop(mode='nac', gains=PRESS_GAINS, q0=HOME_Q, part=clutch.HUB, scene=scene)
    try:
        start = loop.model.forward_kinematics(loop.world.arm_state().position)
        target = start - np.array([0.0, 0.0, 0.032, 0.0])
        velocity = np.zeros(4)
        for k in range(int(seconds * 1000)):
            if hub_turn is not None and k > 500:
                target[3] += hub_turn * 1e-3
                velocity[3] = hub_turn
            loop.step(target.copy(), velocity)
        tcp = loop.model.forward_kinematics(loop.world.arm_state().position)
        return {'depth': task.ring_top_z(1) - tcp[2], 'hub_yaw': tcp[3] - start[3],
                'ring': built['fixture'].ring_states()[0],
                'load': built['fixture'].loads_n[0]}
    finally:
        loop.close()


def test_an_aligned_hub_passes_the_ring():
    assert press()['depth'] > clutch.RING_THICKNESS_M


def test_an_offset_within_the_clearance_passes():
    assert press(ring_offset=(0.1e-3, 0.0))['depth'] > clutch.RING_THICKNESS_M


def test_teeth_on_teeth_block_the_hub():
    result = press(ring_yaw=clutch.PITCH_RAD / 2)
    assert abs(result['depth']) < 0.5e-3           # on the tooth tops, pressing
    assert result['load'] > 10.0                    # the press loads the ring's friction


def test_an_offset_beyond_the_clearance_blocks_the_hub():
    assert abs(press(ring_offset=(1.2e-3, 0.0))['depth']) < 0.5e-3


def test_a_floating_ring_lets_an_offset_hub_in_and_turns_with_it():
    result = press(ring_offset=(0.6e-3, 0.3e-3), clamp=False, hub_turn=0.3, seconds=2.0)
    assert result['depth'] > clutch.RING_THICKNESS_M / 2          # the ring moved to the hub
    x, y, yaw = result['ring']
    assert (x, y) != pytest.approx((0.6e-3, 0.3e-3), abs=1e-5)   # it moved
    assert result['hub_yaw'] > 0.2
    # Engaged, the ring turns with the hub against its face friction (it started at 0); it
    # lags by the flank play and the chamfers' slip.
    assert 0.5 * result['hub_yaw'] < yaw < result['hub_yaw'] + 0.02
