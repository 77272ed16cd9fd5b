"""The installed layout that `ros2 run force_guided_assembly <exe>` relies on."""

import os
from pathlib import Path
import subprocess
import sys

import pytest

pytestmark = pytest.mark.unit

PREFIX = Path(sys.prefix)
EXECUTABLES = ('adept_sim', 'ft_sensor', 'nac_controller', 'assembly_supervisor', 'bag_recorder',
               'bag_player', 'bag', 'bringup', 'demo', 'campaign', 'identify')


def test_ament_index_marker_and_share_files():
    assert (PREFIX / 'share/ament_index/resource_index/packages/force_guided_assembly').is_file()
    share = PREFIX / 'share/force_guided_assembly'
    for name in ('package.xml', 'urdf/adept_one.urdf', 'config/plant.yaml',
                 'config/identified.yaml', 'config/ft_sensor.yaml'):
        assert (share / name).is_file(), name


@pytest.mark.parametrize('name', EXECUTABLES)
def test_every_executable_is_in_lib_and_runs(name):
    launcher = PREFIX / 'lib/force_guided_assembly' / name
    assert launcher.is_file() and os.access(launcher, os.X_OK)
    assert (PREFIX / 'bin' / name).is_file()       # the console script it hands over to


def test_a_launcher_reaches_its_program():
    result = subprocess.run([str(PREFIX / 'lib/force_guided_assembly/bringup'), '--help'],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0
    assert '--single-process' in result.stdout and '--params-file' in result.stdout
