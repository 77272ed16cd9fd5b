"""Offline trials: the node graph's cores on the closed loop, from a task name and a seed."""

from pathlib import Path

import pytest

from adept_common.params import ParamError
from assembly_rigs.trial import run_offline, split_params

pytestmark = pytest.mark.closed_loop

PLUGIN = Path(__file__).resolve().parent / 'plugins' / 'press_release' / 'registration.py'


@pytest.fixture
def toy(monkeypatch):
    monkeypatch.setenv('FGA_ASSEMBLY_PLUGINS', str(PLUGIN))
    return 'press_release'


def test_a_trial_is_a_function_of_task_parameters_and_seed(toy):
    first, _ = run_offline(toy, 4, {'press_force_n': 18.0, 'depth_m': 0.006})
    again, _ = run_offline(toy, 4, {'press_force_n': 18.0, 'depth_m': 0.006})
    other, _ = run_offline(toy, 5, {'press_force_n': 18.0, 'depth_m': 0.006})
    for result in (first, again, other):
        result.pop('wall_time_s')
    assert first == again                               # same seed: the same trial
    assert first['outcome'] == 'assembled' and first['seed'] == 4
    assert other['figures'] != first['figures']          # another seed: other sensor noise
    assert first['figures']['press_force_mean_n'] == pytest.approx(18.0, rel=0.3)


def test_an_observer_sees_every_step_with_the_fixture_and_changes_nothing(toy):
    seen = []

    def observe(loop, fixture, core):
        seen.append((loop.world.time_s, fixture is not None, core.state_name))

    watched, _ = run_offline(toy, 4, {'depth_m': 0.006}, observe=observe)
    plain, _ = run_offline(toy, 4, {'depth_m': 0.006})
    for result in (watched, plain):
        result.pop('wall_time_s')
    assert watched == plain
    assert len(seen) == watched['steps'] + 1            # every step, and the last sensing
    times = [t for t, _, _ in seen]
    assert times == sorted(times) and len(set(times)) == len(times)
    assert all(has_fixture for _, has_fixture, _ in seen)
    assert {'DESCEND', 'PRESS', 'RELEASE'} <= {state for _, _, state in seen}


def test_the_trial_configures_the_controller_and_the_rcc(toy):
    result, trace = run_offline(toy, 0, {'controller': 'ifc', 'rcc': 'compliant'},
                                trace_every=10)
    assert result['controller'] == 'ifc' and result['rcc'] == 'compliant'
    assert result['outcome'] == 'assembled'
    assert trace.state[0] == 'CONFIGURING' and 'PRESS' in trace.state
    assert [e['to'] for e in trace.events] == ['DESCEND', 'PRESS', 'RELEASE', 'DONE']


def test_parameters_are_sorted_into_fixture_and_assembly_and_checked(toy):
    assert split_params(toy, {'depth_m': 0.01, 'rcc': 'locked'}) == (
        {'depth_m': 0.01}, {'rcc': 'locked'})
    with pytest.raises(ParamError, match='unknown press_release parameter.*depht_m'):
        split_params(toy, {'depht_m': 0.01})
    with pytest.raises(ParamError, match=r'depth_m must lie in \[0.002, 0.05\]'):
        run_offline(toy, 0, {'depth_m': 0.5})


def test_a_two_layer_peg_in_hole_assembles_offline():
    result, _ = run_offline('peg_in_hole', 3, {'layers': 2, 'strategy': 'improved'})
    assert result['outcome'] == 'assembled', result
    assert set(result['figures']['search_time_per_layer_s']) == {'1', '2'}
    assert result['figures']['boundary_location_s'] == 0.0     # improved: known centre
