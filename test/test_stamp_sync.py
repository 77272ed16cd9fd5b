"""StampSync: one answer per lockstep step, whatever the arrival order or re-offers."""

import pytest

from adept_common.stamp_sync import StampSync

pytestmark = pytest.mark.unit


def make():
    fired, repeated = [], []
    sync = StampSync(('a', 'b'), lambda stamp, msgs: fired.append((stamp, msgs)),
                     repeat=lambda: repeated.append(True))
    return sync, fired, repeated


def test_fires_once_all_inputs_share_a_stamp_in_any_order():
    sync, fired, _ = make()
    sync.put('b', 0, 'b0')
    assert not fired
    sync.put('a', 0, 'a0')
    sync.put('a', 1, 'a1')
    assert fired == [(0, {'a': 'a0', 'b': 'b0'})]
    sync.put('b', 1, 'b1')
    assert fired[-1] == (1, {'a': 'a1', 'b': 'b1'})


def test_a_reoffered_step_repeats_instead_of_firing_again():
    sync, fired, repeated = make()
    sync.put('a', 0, 'a0')
    sync.put('b', 0, 'b0')
    sync.put('a', 0, 'a0 again')
    assert not repeated                     # only one input re-delivered so far
    sync.put('b', 0, 'b0 again')
    assert len(fired) == 1 and repeated == [True]
