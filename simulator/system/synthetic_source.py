"""Synthetic keyframe source for link-only runs: periodic or Poisson arrivals with a size law.

Arrivals are chained one-shot events with a callback (no generator process): one event per
keyframe. The source tells its uploader when it will call next, so the uploader can defer work.
"""

from collections.abc import Callable

import numpy as np
import simpy

from simulator.net.records import BLOCKED
from simulator.net.uploader import EdgeUploader
from simulator.net.wakeup import Wakeup
from simulator.system.config import Arrival, SizeDistribution, SyntheticSourceConfig

BYTES_PER_MB = 1_000_000  # MB is 10^6 bytes, Mbps 10^6 bit/s, everywhere in slamsim


def size_sampler(config: SyntheticSourceConfig, rng: np.random.Generator) -> Callable[[], int]:
    mean = config.mean_size_mb * BYTES_PER_MB
    std = config.std_size_mb * BYTES_PER_MB
    if config.size_distribution is SizeDistribution.CONSTANT or std == 0:
        size = int(mean)
        return lambda: size
    if config.size_distribution is SizeDistribution.NORMAL:
        return lambda: max(1, int(rng.normal(mean, std)))
    sigma2 = float(np.log1p((std / mean) ** 2))  # lognormal with the given mean and std
    mu = float(np.log(mean)) - sigma2 / 2
    return lambda: max(1, int(rng.lognormal(mu, np.sqrt(sigma2))))


class SyntheticSource:
    """Offers keyframes to one agent's uploader until `stop_s`. Under the block policy the
    producer holds the refused keyframe and offers it again when Q_t shrinks; arrivals resume
    one period after that."""

    def __init__(
        self,
        env: simpy.Environment,
        config: SyntheticSourceConfig,
        uploader: EdgeUploader,
        rng: np.random.Generator,
        stop_s: float,
    ) -> None:
        self.env = env
        self.uploader = uploader
        self.stop_s = stop_s
        self.period_s = 1.0 / config.rate_hz
        self.poisson = config.arrival is Arrival.POISSON
        self.rng = rng
        self.next_size = size_sampler(config, rng)
        self.seq = 0
        self._held: tuple[int, float] | None = None  # (size, created) refused under block
        self._gap_s: float | None = None  # the gap to the next arrival, once drawn
        if self.poisson:
            first = float(rng.exponential(self.period_s))
        else:
            first = float(rng.uniform(0.0, self.period_s)) if config.random_phase else 0.0
        self._schedule(first)

    def _schedule(self, gap_s: float) -> None:
        at_s = self.env.now + gap_s
        if at_s < self.stop_s:
            Wakeup(self.env, at_s, self._arrival, None)
            self.uploader.expect_call_at(at_s)

    def _arrival(self, _event: object) -> None:
        """A new keyframe (or, after a block, the held one) is offered now."""
        now = self.env._now  # = env.now without the property call (hot path; simpy 4.1, pinned)
        held = self._held
        if held is None:
            size, created = self.next_size(), now
        else:
            (size, created), self._held = held, None
        if self._gap_s is None:  # drawn before offering, so the uploader knows when we call next
            self._gap_s = float(self.rng.exponential(self.period_s)) if self.poisson else self.period_s
        next_s = now + self._gap_s
        uploader = self.uploader
        if uploader.offer(self.seq, size, created, None, next_s if next_s < self.stop_s else None) is BLOCKED:
            uploader.expect_call_at(None)  # we wait for space instead; the gap is kept for the retry
            self._held = (size, created)
            uploader.space_freed().callbacks.append(self._arrival)
            return
        self._gap_s = None
        self.seq += 1
        if next_s < self.stop_s:
            Wakeup(self.env, next_s, self._arrival, None)
