"""Buffered streams of random draws: a scalar draw from numpy costs ~0.3 µs, one from a block ~40 ns.

A stream is the `__next__` of a C-level iterator over blocks of 4096 uniforms, optionally mapped
block-wise by a vectorized function (delays, loss decisions), so the hot path makes no Python call.
"""

from collections.abc import Callable
from itertools import chain, repeat
from typing import Any

import numpy as np

BLOCK = 4096

UniformStream = Callable[[], float]


def uniform_stream(rng: np.random.Generator, transform: Callable[[np.ndarray], np.ndarray] | None = None) -> Any:
    """A function returning the next value of `transform(u)` for uniform [0, 1) draws u of one seeded
    generator (u itself without a transform). Deterministic: the same generator gives the same values."""

    def block(_: None) -> list[Any]:
        u = rng.random(BLOCK)
        return (u if transform is None else transform(u)).tolist()

    return chain.from_iterable(map(block, repeat(None))).__next__
