"""The cores' small-vector helpers give numpy's answers, bit for bit, NaN and infinities too."""

from hypothesis import given, strategies as st
import numpy as np
import pytest

from adept_common.small_vectors import all_true, any_true, clip, finite_array

pytestmark = pytest.mark.unit

doubles = st.floats(allow_nan=True, allow_infinity=True, width=64)
vectors = st.lists(doubles, min_size=0, max_size=12)


@given(vectors)
def test_finite_array_agrees_with_numpy(values):
    array = np.array(values, dtype=float)
    assert finite_array(array) == bool(np.isfinite(array).all())
    assert finite_array(array.reshape(1, -1)) == bool(np.isfinite(array).all())


@given(vectors)
def test_any_and_all_agree_with_numpy(values):
    array = np.array(values, dtype=float)
    for view in (array, array.reshape(1, -1), array != 0.0):
        assert any_true(view) == bool(view.any())
        assert all_true(view) == bool(view.all())


@given(st.lists(st.tuples(doubles, doubles, doubles), min_size=1, max_size=6))
def test_clip_is_np_clip_to_the_bit(triples):
    values, lower, upper = (np.array(column, dtype=float) for column in zip(*triples))
    with np.errstate(invalid='ignore'):
        expected = np.clip(values, lower, upper)
        assert clip(values, lower, upper).tobytes() == expected.tobytes()
        # A scalar bound, as the cores' clips of a vector by one limit.
        assert clip(values, -1.5, 2.0).tobytes() == np.clip(values, -1.5, 2.0).tobytes()
