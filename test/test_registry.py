"""The assembly registry, parameter sets, seeds, parts, and the package boundaries."""

import ast
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from adept_common import registry
from adept_common.params import param, ParamError, ParamSet
from adept_common.resources import share_file
from adept_common.seeding import seeded_rng
from adept_sim.parts import Box, Cylinder, Part, PartError, PEG, urdf_with_part
from adept_sim.world import WorldError

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = Path(__file__).resolve().parent / 'plugins' / 'press_release' / 'registration.py'


def test_the_registry_resolves_both_sides_of_an_assembly():
    assert 'peg_in_hole' in registry.names()
    fixture, assembly = registry.fixture('peg_in_hole'), registry.assembly('peg_in_hole')
    assert fixture.name == assembly.name == 'peg_in_hole'
    task = fixture.task(3, layers=2)
    assert fixture.task_from_json(task.to_json()) == task
    automaton = assembly.build(task, assembly.create_params(strategy='improved'))
    assert automaton.name == 'peg_in_hole'
    message = "unknown assembly 'jigsaw'; registered: peg_in_hole"
    with pytest.raises(registry.RegistryError, match=message):
        registry.fixture('jigsaw')


def test_plugins_come_from_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(registry.PLUGINS_ENV, str(PLUGIN))
    assert registry.names()[-1] == 'press_release'
    assert registry.assembly('press_release').params.create(press_force_n=12).press_force_n \
        == 12.0
    twice = tmp_path / 'twice.py'
    twice.write_text('from adept_common.registry import Registration\n'
                     "REGISTRATIONS = (Registration('peg_in_hole', 'a', 'b'),)\n")
    monkeypatch.setenv(registry.PLUGINS_ENV, str(twice))
    with pytest.raises(registry.RegistryError, match="'peg_in_hole' is registered twice"):
        registry.names()
    empty = tmp_path / 'empty.py'
    empty.write_text('X = 1\n')
    monkeypatch.setenv(registry.PLUGINS_ENV, str(empty))
    with pytest.raises(registry.RegistryError, match='defines no REGISTRATIONS'):
        registry.names()
    monkeypatch.setenv(registry.PLUGINS_ENV, str(tmp_path / 'missing.py'))
    with pytest.raises(registry.RegistryError, match='does not exist'):
        registry.names()
    with pytest.raises(registry.RegistryError, match='lower case letters'):
        registry.Registration('Bad Name', 'a', 'b')


@dataclass(frozen=True)
class Sample(ParamSet):
    speed_m_s: float = param(0.01, 'speed', low=0.0, high=1.0)
    mode: str = param('a', 'mode', choices=('a', 'b'))
    count: int = param(3, 'count', low=1, high=10)
    flag: bool = param(False, 'a switch')
    sizes: tuple = param((), 'sizes', array='double')


def test_parameter_sets_coerce_and_refuse_with_the_reason():
    values = Sample.create(speed_m_s=1, count=4.0, sizes=[0.1, 0.2])
    assert values.speed_m_s == 1.0 and values.count == 4 and values.sizes == (0.1, 0.2)
    assert values.as_dict()['sizes'] == [0.1, 0.2]
    for kwargs, message in [({'spede': 1.0}, 'unknown Sample parameter.*spede'),
                            ({'mode': 'c'}, "mode must be one of a, b; got 'c'"),
                            ({'speed_m_s': 2.0}, r'speed_m_s must lie in \[0, 1\], got 2'),
                            ({'speed_m_s': float('nan')}, 'speed_m_s must be finite'),
                            ({'count': 2.5}, 'count must be an integer'),
                            ({'flag': 1}, 'flag must be true or false'),
                            ({'speed_m_s': 'fast'}, 'speed_m_s must be a number'),
                            ({'sizes': 'big'}, 'sizes must be a list')]:
        with pytest.raises(ParamError, match=message):
            Sample.create(**kwargs)


def test_one_seed_gives_independent_named_streams():
    a = seeded_rng(7, 'ft_sensor/noise').normal(size=5)
    assert np.array_equal(a, seeded_rng(7, 'ft_sensor/noise').normal(size=5))
    assert not np.array_equal(a, seeded_rng(7, 'task/peg_in_hole').normal(size=5))
    assert not np.array_equal(a, seeded_rng(8, 'ft_sensor/noise').normal(size=5))
    # A stream that predates the names keeps its numbers (release 0.2's peg-in-hole tasks).
    assert np.array_equal(seeded_rng(3, 'task/old', legacy_id=5).uniform(size=4),
                          np.random.default_rng([3, 5]).uniform(size=4))
    with pytest.raises(ValueError, match='seed must be a non-negative integer'):
        seeded_rng(-1, 'x')


def test_the_peg_part_is_the_urdf_peg():
    urdf = share_file('urdf/adept_one.urdf').read_text()
    rewritten = urdf_with_part(urdf, PEG)
    assert rewritten.count('<link name="part">') == 1
    assert 'radius="0.0255000" length="0.1000000"' in rewritten
    with pytest.raises(PartError, match='below the tool point'):
        Part('long', (Cylinder(0.01, 0.2, (0, 0, -0.1)),), 0.1, (0, 0, 0), (1e-4,) * 3)


def test_a_part_of_several_shapes_is_grasped_released_and_regrasped(make_world, urdf_path,
                                                                    plant):
    from adept_sim.world import AdeptWorld
    teeth = tuple(Box((0.004, 0.002, 0.01), (0.03 * np.cos(a), 0.03 * np.sin(a), -0.09), a)
                  for a in np.linspace(0, 2 * np.pi, 6, endpoint=False))
    hub = Part('hub', (Cylinder(0.028, 0.1, (0.0, 0.0, -0.05)),) + teeth, mass_kg=0.4,
               com_m=(0.0, 0.0, -0.05), inertia_kgm2=(3e-4, 3e-4, 1.6e-4))
    world = AdeptWorld(urdf_path, plant, part=hub)
    try:
        world.reset()
        shapes = pb.getCollisionShapeData(world.robot, world.part_link,
                                          physicsClientId=world.client)
        assert len(shapes) == 7                          # the core and six teeth
        world.release_part()
        assert len(pb.getCollisionShapeData(world.free_part, -1,
                                            physicsClientId=world.client)) == 7
        world.grasp_part()                               # right after release: in reach
        assert world.grasped and world.free_part is None
        world.release_part()
        for _ in range(300):
            world.step(np.zeros(4))                      # the hub falls away
        with pytest.raises(WorldError, match='no part within reach'):
            world.grasp_part()
    finally:
        world.close()


def imports_of(path: Path) -> set:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split('.')[0])
    return names


# What each package may import of ours (DESIGN.md "Dependencies and plug-ins").
ALLOWED = {
    'adept_common': {'adept_common'},
    'adept_sim': {'adept_common', 'adept_sim'},
    'adept_nac': {'adept_common', 'adept_nac'},
    'assembly_supervisor': {'adept_common', 'adept_sim', 'adept_nac', 'assembly_supervisor'},
    'assembly_records': {'adept_common', 'adept_sim', 'assembly_supervisor',
                         'assembly_records'},
    'assembly_rigs': set(ALL := ('adept_common', 'adept_sim', 'adept_nac',
                                 'assembly_supervisor', 'assembly_records', 'assembly_rigs')),
}


@pytest.mark.parametrize('package', sorted(ALLOWED))
def test_imports_run_one_way(package):
    for path in sorted((ROOT / package).rglob('*.py')):
        ours = imports_of(path) & set(ALL)
        assert ours <= ALLOWED[package], f'{path.relative_to(ROOT)} imports {ours}'


def test_only_the_assemblys_own_modules_and_the_registry_name_it():
    for path in sorted(p for package in ALLOWED for p in (ROOT / package).rglob('*.py')):
        if path.stem == 'peg_in_hole' or path.name == 'registry.py':
            continue
        text = path.read_text()
        assert 'peg_in_hole' not in text or path.name == 'demo.py' and text.count(
            'peg_in_hole') == 1, f'{path.relative_to(ROOT)} names peg_in_hole'


@pytest.mark.parametrize('text', ['[]', '3', '"x"', '{"name": 7}', '{"name": "peg_in_hole"}',
                                  '{"name": "peg_in_hole", "seed": -1}', 'not json'])
def test_a_malformed_scene_task_is_a_value_error(text):
    # Found by fuzzing /scene/task: '[]' ended the supervisor with an AttributeError.
    from assembly_supervisor.spec import task_from_json
    with pytest.raises(ValueError):
        task_from_json(text)
