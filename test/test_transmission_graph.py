"""The clutch and the sun gear through the real node graph, one short trial each.

The graph must give the offline trial's outcome for the same seed (one meaning of seed).
"""

import pytest

from assembly_rigs import demo
from assembly_rigs.trial import run_offline

pytestmark = pytest.mark.graph


def test_a_forward_clutch_with_small_offsets_assembles_through_the_graph():
    values = {'max_eccentricity_m': 0.0003}
    result = demo.run('forward_clutch', seed=7, values=values, timeout_s=180.0)
    assert result is not None, 'no result'
    assert result['outcome'] == 'assembled', result
    assert result['figures']['rings_passed'] == 5
    assert result['controller'] == 'nac' and result['rcc'] == 'compliant'
    offline, _ = run_offline('forward_clutch', 7, values)
    assert offline['outcome'] == result['outcome']


def test_a_sun_gear_without_the_ring_assembles_through_the_graph():
    values = {'confining_ring': False}
    result = demo.run('sun_gear', seed=3, values=values, timeout_s=180.0)
    assert result is not None, 'no result'
    assert result['outcome'] == 'assembled', result
    assert result['figures']['strategy_used'] == 'trivial'
    assert result['figures']['peak_mz_nm'] < 1.0
