"""numpy on the cores' 4- and 6-vectors, without the Python layers around its C functions.

The 1 kHz cores (plant, controller, sensor chain, supervisor) call numpy's reductions and
clipping on a handful of doubles several times per step. On arrays this small the Python
wrappers cost more than the work: `np.clip` 2.3 us against 0.5 us for the ufunc it calls,
`array.any()` 1.3-1.5 us against 0.15 us for `any(array.tolist())`. Each function here gives
the same answer (the same C code, or exact comparisons) as the numpy call it stands for.
"""

import math

import numpy as np

try:
    from numpy._core.umath import clip as _clip_ufunc     # numpy 2 (requirements.txt pins it)
except ImportError:                                        # another layout: the public one
    _clip_ufunc = np.clip


def clip(array, lower, upper) -> np.ndarray:
    """Clip between two bounds: np.clip with both bounds, through the ufunc it calls."""
    return _clip_ufunc(array, lower, upper)


def any_true(array: np.ndarray) -> bool:
    """Whether any element is non-zero (True, or a non-zero number): array.any()."""
    return any(array.ravel().tolist())


def all_true(array: np.ndarray) -> bool:
    """Whether every element is non-zero: array.all()."""
    return all(array.ravel().tolist())


def all_finite(values) -> bool:
    """Whether every value is a finite number."""
    return all(map(math.isfinite, values))


def finite_array(array: np.ndarray) -> bool:
    """Whether every value of a float array is finite: np.isfinite(array).all().

    np.isfinite(array).all() costs about 2 us per call; on the lockstep messages' few doubles,
    all_finite over tolist() is 0.3 us (the nodes check every message's values).
    """
    return all_finite(array.ravel().tolist())
