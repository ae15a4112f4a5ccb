"""The specialised `transmit`s of the two common links give exactly what the general path gives."""

import dataclasses

import numpy as np
import pytest

from simulator.net.config import LinkConfig
from simulator.net.link import Link

LINKS = {
    "delay_only": {"delay_ms": 50, "jitter_ms": 20, "loss": {"model": "bernoulli", "rate": 0.05}},
    "delay_only_no_jitter": {"delay_ms": 0.06},
    "constant_rate": {
        "bandwidth_mbps": 50,
        "delay_ms": 50,
        "jitter_ms": 20,
        "loss": {"model": "bernoulli", "rate": 0.1},
    },
    "constant_rate_small_queue": {"bandwidth_mbps": 5, "delay_ms": 10, "queue": {"packets": 400}},
    "constant_rate_byte_queue": {"bandwidth_mbps": 5, "jitter_ms": 30, "queue": {"bytes": 800_000}},
}


@pytest.mark.parametrize("name", LINKS)
def test_specialised_transmit_equals_the_general_path(name):
    config = LinkConfig.model_validate(LINKS[name])
    fast, general = (Link(config, 3, "link", 100.0) for _ in range(2))
    assert fast.transmit.__func__ is not Link.transmit  # a specialisation is in use
    offers = np.random.default_rng(0)
    t = 0.0
    for _ in range(3000):  # bursts and idle gaps, so the queue fills, overflows and empties
        t += float(offers.exponential(0.05))
        size = int(offers.integers(1, 600_000))
        assert fast.transmit(t, size) == Link.transmit(general, t, size)
    assert dataclasses.asdict(fast.stats) == dataclasses.asdict(general.stats)
    assert fast.backlog_packets(t) == general.backlog_packets(t)
    assert general.stats.queue_full or not config.rate_limited  # the queue limit was exercised
