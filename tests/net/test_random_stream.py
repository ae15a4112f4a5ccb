"""Buffered random streams give exactly the generator's own sequence, whatever the block sizes."""

import numpy as np

from simulator.net.random_stream import BLOCK, uniform_stream


def test_growing_blocks_give_the_generators_sequence():
    n = 3 * BLOCK + 5
    expected = np.random.default_rng(11).random(n)
    stream = uniform_stream(np.random.default_rng(11))
    assert [stream() for _ in range(n)] == expected.tolist()


def test_a_transform_is_applied_to_every_draw():
    n = BLOCK + 100
    expected = np.random.default_rng(3).random(n) < 0.25
    stream = uniform_stream(np.random.default_rng(3), lambda u: u < 0.25)
    assert [stream() for _ in range(n)] == expected.tolist()
