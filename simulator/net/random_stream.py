"""A buffered stream of uniform draws: scalar draws from numpy cost ~0.3 µs each, a block ~5 ns."""

from collections.abc import Callable, Iterator

import numpy as np

BLOCK = 4096

UniformStream = Callable[[], float]


def uniform_stream(rng: np.random.Generator) -> UniformStream:
    """A function returning the next uniform [0, 1) value of one seeded generator (deterministic)."""

    def blocks() -> Iterator[float]:
        while True:
            yield from rng.random(BLOCK).tolist()

    return blocks().__next__
