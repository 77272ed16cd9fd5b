"""Shared fixtures: the installed robot description, plant, a world factory, rclpy.

Every test belongs to exactly one layer (marker unit, closed_loop or graph; setup.cfg).
"""

import os

import numpy as np
import pytest
import rclpy

from adept_common.resources import share_file
from adept_common.robot import RobotModel
from adept_nac.control import IdentifiedParams
from adept_sim.plant import load_plant
from adept_sim.world import AdeptWorld
from assembly_rigs.graph import isolated_domain_id

LAYERS = ('unit', 'closed_loop', 'graph')


def pytest_collection_modifyitems(config, items):
    """Refuse a test that is in no layer, or in two."""
    for item in items:
        layers = [name for name in LAYERS if item.get_closest_marker(name) is not None]
        if len(layers) != 1:
            raise pytest.UsageError(f'{item.nodeid} must have exactly one of the markers '
                                    f"{', '.join(LAYERS)} (has {layers or 'none'})")


@pytest.fixture(scope='session')
def urdf_path():
    return share_file('urdf/adept_one.urdf')


@pytest.fixture(scope='session')
def model(urdf_path):
    return RobotModel.from_file(urdf_path)


@pytest.fixture(scope='session')
def plant():
    return load_plant(share_file('config/plant.yaml'))


@pytest.fixture(scope='session')
def ident():
    return IdentifiedParams.load(share_file('config/identified.yaml'))


@pytest.fixture
def make_world(urdf_path, plant):
    worlds = []

    def factory(plant_params=None, q=None):
        world = AdeptWorld(urdf_path, plant_params or plant)
        if q is not None:
            world.reset(np.asarray(q, float))
        worlds.append(world)
        return world

    yield factory
    for world in worlds:
        world.close()


@pytest.fixture(scope='module')
def ros():
    """Rclpy in this process on an isolated domain, for one test module."""
    os.environ['ROS_DOMAIN_ID'] = str(isolated_domain_id())
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    rclpy.init()
    yield
    rclpy.try_shutdown()
