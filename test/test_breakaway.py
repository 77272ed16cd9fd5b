"""The break-away device (thesis ch. 2): trips on a tangential force or bending moment, the
lower end-effector dangles on its tether, a reset re-attaches it; the supervisor core ends
an assembly on a trip and refuses starts until the reset."""

import numpy as np
import pybullet as pb
import pytest

from adept_sim.plant import BreakawayParams, PlantConfigError
from adept_sim.world import SENSOR_BELOW_BREAKAWAY_M, STACK_COM_M, WorldError

pytestmark = pytest.mark.closed_loop


def hold_still(world, steps, *, push=None):
    """Brake the arm (zero effort, joints held) and step, pushing the peg tip if asked."""
    world.set_brake(True)
    for _ in range(steps):
        if push is not None:
            world.apply_external_force(push)
        world.step(np.zeros(4))
    world.consume_external_force()


def test_a_push_above_the_tangential_limit_trips_it_and_a_reset_reattaches(make_world):
    world = make_world()
    world.set_breakaway_limits(120.0, 0.0)          # the bending criterion off
    hold_still(world, 200)
    resting = world.sensor_wrench()
    hold_still(world, 50, push=[60.0, 0.0, 0.0])    # half the limit: engaged
    assert world.breakaway_tripped is None
    assert 55.0 < world.breakaway_peak[0] < 120.0
    hold_still(world, 50, push=[0.0, 150.0, 0.0])
    tripped = world.breakaway_tripped
    assert tripped is not None and tripped['cause'].startswith('tangential force')
    assert tripped['tangential_force_n'] > 120.0 and world.breakaway_trips == 1
    # Disengaged: the stack hangs on its tether below the break-away, the JR3 goes with it
    # (it reads almost nothing), the gripper cannot be used, nothing blows up.
    body = world._breakaway[0]
    hold_still(world, 500)
    pivot = world.link_pose('breakaway')[0] - [0.0, 0.0, SENSOR_BELOW_BREAKAWAY_M]

    def centre():
        return np.array(pb.getBasePositionAndOrientation(body, physicsClientId=world.client)[0])
    assert np.linalg.norm(centre() - pivot) == pytest.approx(STACK_COM_M, abs=1e-3)
    assert centre()[2] < pivot[2] - 0.1                       # straight down
    for _ in range(100):                                      # a knock: it swings
        pb.applyExternalForce(body, -1, [20.0, 0.0, 0.0], centre().tolist(), pb.WORLD_FRAME,
                              physicsClientId=world.client)
        world.step(np.zeros(4))
    assert centre()[0] - pivot[0] > 0.02
    assert np.linalg.norm(centre() - pivot) == pytest.approx(STACK_COM_M, abs=2e-3)
    hold_still(world, 500)
    assert np.all(np.isfinite(world.arm_state().position))
    assert np.linalg.norm(world.sensor_wrench()[:3]) < 1.0
    with pytest.raises(WorldError, match='break-away device tripped'):
        world.release_part()
    world.reset()
    assert world.breakaway_tripped is None and world.breakaway_trips == 1
    hold_still(world, 200)
    np.testing.assert_allclose(world.sensor_wrench(), resting, atol=0.05)
    world.release_part()                             # the gripper works again


def test_the_bending_moment_criterion_and_the_limits_validation(make_world):
    world = make_world()
    world.set_breakaway_limits(0.0, 15.0)           # the tangential criterion off
    hold_still(world, 100, push=[80.0, 0.0, 0.0])   # ~0.23 m below it: ~18 N m
    assert world.breakaway_tripped['cause'].startswith('bending moment')
    with pytest.raises(WorldError, match='tangential_force_n must be a number >= 0'):
        world.set_breakaway_limits(-1.0, 10.0)
    with pytest.raises(PlantConfigError, match='bending_moment_nm must be a number >= 0'):
        BreakawayParams(10.0, float('nan'))


def test_disabled_it_never_trips(make_world):
    world = make_world()
    world.set_breakaway_limits(0.0, 0.0)
    hold_still(world, 50, push=[400.0, 0.0, 0.0])
    assert world.breakaway_tripped is None


def test_a_load_must_last_the_devices_duration_to_trip_it(make_world, monkeypatch):
    world = make_world()
    assert world.breakaway_limits.duration_s == pytest.approx(0.003)   # config/plant.yaml
    loads = iter([[300.0, 0.0]] * 2 + [[0.0, 0.0]] + [[300.0, 0.0]] * 3)
    monkeypatch.setattr(world, 'breakaway_load', lambda: np.array(next(loads)))
    for _ in range(3):          # two steps over 250 N, then below: solver spikes, no trip
        world.step(np.zeros(4))
    assert world.breakaway_tripped is None
    for _ in range(2):
        world.step(np.zeros(4))
    assert world.breakaway_tripped is None
    world.step(np.zeros(4))     # the third step in a row: 3 ms over the limit
    assert world.breakaway_tripped['cause'] == 'tangential force 300.0 N above 250 N'
