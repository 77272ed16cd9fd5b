"""The identification experiments on the closed loop, noise on, against the plant's truth.

The issue's accuracy figures: Coulomb friction within 10%, gravity within 5%, inertias within
10%, dead bands within 0.3 N m, the J3 gain within 5% (bench/identify.py measures them
through the graph).
"""

import numpy as np
import pytest
import yaml

from adept_common.resources import share_file
from adept_nac import identification as ic
from adept_nac.control import IdentifiedParams
from adept_sim.world import identification_truth
from assembly_rigs.identify import identified_yaml, OfflineRig, run_experiments

pytestmark = pytest.mark.closed_loop


# Two actuators per run (as `identify --joint N` runs a subset), so that the two halves
# take a test worker each; the others are held by the controller with the file's values.
@pytest.mark.parametrize('actuators, seed', [((0, 1), 4211), ((2, 3), 4213)])
def test_every_joint_identified_within_the_figures(ident, actuators, seed):
    rig = OfflineRig(seed=seed, noise=True)
    try:
        results = run_experiments(rig, ic.EXPERIMENTS, actuators, ident)
        true = identification_truth(rig.loop.world, np.array(ic.START_Q))
    finally:
        rig.close()
    motors, friction, inertia = (results[k] for k in ('motors', 'friction', 'inertia'))
    assert set(motors) == set(friction) == set(inertia) == set(actuators)
    for a in actuators:
        assert friction[a].coulomb == pytest.approx(true['coulomb'][a], rel=0.10), a
        assert inertia[a].inertia == pytest.approx(true['inertia'][a], rel=0.10), a
        if a in (2, 3):
            assert motors[a].gravity == pytest.approx(true['gravity'][a], rel=0.05), a
            assert friction[a].load == pytest.approx(true['gravity'][a], rel=0.05), a
        else:
            assert abs(motors[a].dead_band - true['dead_band'][a]) < 0.3, a
        # The corrections found make the output what was desired (the thesis' repeat of 3.1).
        for desired, output in motors[a].check:
            assert output == pytest.approx(desired, rel=0.05, abs=0.05), (a, desired)
    if 1 in actuators:
        # J2's wind-up (thesis 3.2) seen as the sweeps' slope, not as friction.
        assert friction[1].position_slope == pytest.approx(true['windup_j2'], rel=0.25)
    if 2 in actuators:
        assert motors[2].gain == pytest.approx(true['gain3'], rel=0.05)
        assert motors[2].offset == pytest.approx(true['output_offset'][2], abs=0.5)
    # The file written from them is the schema the controller loads.
    base = yaml.safe_load(share_file('config/identified.yaml').read_text())
    data = ic.updated_identified(base, motors=motors, friction=friction, inertia=inertia)
    text = identified_yaml(data, {'experiments': list(ic.EXPERIMENTS),
                                  'actuators': [ic.ACTUATORS[a] for a in actuators],
                                  'conservative': True})
    loaded = IdentifiedParams.from_dict(yaml.safe_load(text))
    for a in actuators:
        assert loaded.coulomb_friction[a] <= friction[a].coulomb + 1e-4, a   # conservative
    if 2 in actuators:
        assert loaded.motor3_offset == pytest.approx(true['output_offset'][2], abs=0.5)
    if 3 in actuators:
        assert loaded.viscous_friction[3] == pytest.approx(true['viscous'][3], rel=0.25)


def test_sweeps_read_with_the_thesis_corrections_see_more_gravity_than_power_off(ident):
    """Thesis 3.2: 53-54 N in the sweeps, 51 N with the power off; here motor 3's amplifier
    offset, which the thesis' corrections do not know, makes the difference."""
    rig = OfflineRig(seed=4212, noise=True)
    try:
        results = run_experiments(rig, ('friction',), (2,), ident)
        true = identification_truth(rig.loop.world, np.array(ic.START_Q))
    finally:
        rig.close()
    assert ident.motor3_offset == 0.0
    sweeps = results['friction'][2].load
    assert sweeps == pytest.approx(true['gravity'][2] - true['output_offset'][2], abs=0.6)
    assert sweeps - true['gravity'][2] > 2.0
