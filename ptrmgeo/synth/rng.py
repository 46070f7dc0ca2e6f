"""The shared RNG policy of the synthetic generators.

Every random number comes from numpy's ``Generator(PCG64(seed))``, drawn in numpy before
a kernel runs and passed to it as an array.  numba kernels never draw random numbers
themselves, so a seed gives the same bits on any machine and with any thread count.
Independent sub-streams (one per octave, per stage, per DEM of a set) come from
``SeedSequence`` keys, never from re-using one generator in an order that could change.
"""

from __future__ import annotations

import numpy as np

from ptrmgeo.errors import ParameterError

#: largest seed accepted (seeds are stored in GeoTIFF tags and CSVs as plain integers)
MAX_SEED = 2**63 - 1


def check_seed(seed: object) -> int:
    """``seed`` as an int; ParameterError unless it is an integer in [0, 2**63-1]."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ParameterError(f"seed: must be an integer in [0, {MAX_SEED}], got {seed!r}")
    seed = int(seed)
    if not 0 <= seed <= MAX_SEED:
        raise ParameterError(f"seed: must be an integer in [0, {MAX_SEED}], got {seed}")
    return seed


def generator(seed: int, *key: int) -> np.random.Generator:
    """A ``Generator(PCG64)`` for ``seed`` and an optional sub-stream ``key`` (non-negative ints).

    ``generator(s)`` is exactly ``Generator(PCG64(s))``; ``generator(s, k1, k2)`` is an
    independent stream derived with ``SeedSequence([s, k1, k2])``.
    """
    seed = check_seed(seed)
    if not key:
        return np.random.Generator(np.random.PCG64(seed))
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, *map(int, key)])))


def derive_seed(seed: int, *key: int) -> int:
    """A child seed (int in [0, 2**63-1]) for ``seed`` and ``key``; stable across versions."""
    seed = check_seed(seed)
    state = np.random.SeedSequence([seed, *map(int, key)]).generate_state(2, dtype=np.uint32)
    return int((int(state[0]) << 31) ^ int(state[1])) & MAX_SEED
