"""Buffered streams of random draws: a scalar draw from numpy costs ~0.3 µs, one from a block ~40 ns.

A stream is the `__next__` of a C-level iterator over blocks of uniforms, optionally mapped
block-wise by a vectorized function (delays, loss decisions), so the hot path makes no Python call.
Blocks start at 512 and double up to 4096: a fleet of 10,000 agents has 40,000 streams, most of which
draw a few dozen values in a short run, and 4096 from the start cost 3 GB and a third of the run.
Drawing in smaller blocks gives the same values (a generator's `random(n)` draws n in sequence).
"""

from collections.abc import Callable, Iterator
from itertools import chain
from typing import Any

import numpy as np

FIRST_BLOCK, BLOCK = 512, 4096


def _block_sizes() -> Iterator[int]:
    size = FIRST_BLOCK
    while size < BLOCK:
        yield size
        size *= 2
    while True:
        yield BLOCK

UniformStream = Callable[[], float]


def uniform_stream(rng: np.random.Generator, transform: Callable[[np.ndarray], np.ndarray] | None = None) -> Any:
    """A function returning the next value of `transform(u)` for uniform [0, 1) draws u of one seeded
    generator (u itself without a transform). Deterministic: the same generator gives the same values."""

    def block(size: int) -> list[Any]:
        u = rng.random(size)
        return (u if transform is None else transform(u)).tolist()

    return chain.from_iterable(map(block, _block_sizes())).__next__
