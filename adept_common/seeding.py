"""One meaning of `seed`: every random stream derives from one seed and a stream name.

A trial is defined by its seed: the task drawn from it, the sensor noise, any initial
shift. Each consumer draws its own independent stream, so adding a consumer never changes
the others' numbers, and an offline run and a graph run of one seed are the same experiment.
"""

import zlib

import numpy as np


def stream_id(stream: str) -> int:
    """Return the integer id of a named stream (crc32 of the name)."""
    if not isinstance(stream, str) or not stream:
        raise ValueError(f'a stream needs a non-empty name, got {stream!r}')
    return zlib.crc32(stream.encode())


def check_seed(seed) -> int:
    """Return a seed as an int, refusing anything but a non-negative integer."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f'seed must be a non-negative integer, got {seed!r}')
    return int(seed)


def seeded_rng(seed: int, stream: str, *, legacy_id: int = None) -> np.random.Generator:
    """Return the generator of one named stream of the common seed.

    legacy_id: a stream whose numbers predate the stream names keeps its old id, so that a
    seed draws what it drew before (named all the same, for the reader).
    """
    number = stream_id(stream) if legacy_id is None else int(legacy_id)
    return np.random.default_rng(np.random.SeedSequence([check_seed(seed), number]))
