"""Build script of the force_guided_assembly ament_python package."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = 'force_guided_assembly'
# Executables of DESIGN.md delivered so far: module:function of each console script.
EXECUTABLES = {
    'adept_sim': 'adept_sim.sim_node:main',
    'ft_sensor': 'adept_sim.ft_sensor_node:main',
    'nac_controller': 'adept_nac.controller_node:main',
    'assembly_supervisor': 'assembly_supervisor.supervisor_node:main',
    'bag_recorder': 'assembly_records.recorder_node:main',
    'bag_player': 'assembly_records.player_node:main',
    'bag': 'assembly_records.bag_cli:main',
    'bringup': 'assembly_rigs.bringup:main',
    'demo': 'assembly_rigs.demo:main',
    'campaign': 'assembly_rigs.campaign:main',
    'identify': 'assembly_rigs.identify:main',
}
PACKAGES = ('adept_common', 'adept_sim', 'adept_nac', 'assembly_supervisor', 'assembly_records',
            'assembly_rigs')


def _files(folder: str, pattern: str) -> list:
    return sorted(str(p) for p in Path(folder).glob(pattern))


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[p for name in PACKAGES for p in (name, name + '.*')]),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', _files('config', '*.yaml')),
        ('share/' + PACKAGE + '/urdf', _files('urdf', '*.urdf')),
        # `ros2 run` looks in lib/<package>; pip ignores setup.cfg's install_scripts, so the
        # launchers in scripts/ (which exec the console script of the same prefix) are data.
        ('lib/' + PACKAGE, _files('scripts', '*')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='force_guided_assembly maintainers',
    maintainer_email='maintainers@force-guided-assembly.invalid',
    description='Force-guided robotic assembly in simulation (AdeptOne, JR3, NAC, automata).',
    license='Apache-2.0',
    entry_points={'console_scripts': [f'{name} = {target}'
                                      for name, target in EXECUTABLES.items()]},
)
