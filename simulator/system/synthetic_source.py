"""Synthetic keyframe source for link-only runs: periodic or Poisson arrivals with a size law.

Arrivals are chained timeouts with a callback (no generator process): one event per keyframe.
"""

from collections.abc import Callable

import numpy as np
import simpy

from simulator.net.protocol import EdgeUploader, Offer
from simulator.system.config import SyntheticSourceConfig

BYTES_PER_MB = 1_000_000  # MB is 10^6 bytes, Mbps 10^6 bit/s, everywhere in slamsim


def size_sampler(config: SyntheticSourceConfig, rng: np.random.Generator) -> Callable[[], int]:
    mean = config.mean_size_mb * BYTES_PER_MB
    std = config.std_size_mb * BYTES_PER_MB
    if config.size_distribution == "constant" or std == 0:
        return lambda: int(mean)
    if config.size_distribution == "normal":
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
        self.poisson = config.arrival == "poisson"
        self.rng = rng
        self.next_size = size_sampler(config, rng)
        self.seq = 0
        self._held: tuple[int, float] | None = None  # (size, created) refused under block
        if self.poisson:
            first = float(rng.exponential(self.period_s))
        else:
            first = float(rng.uniform(0.0, self.period_s)) if config.random_phase else 0.0
        self._schedule(first)

    def _schedule(self, gap_s: float) -> None:
        if self.env.now + gap_s < self.stop_s:
            self.env.timeout(gap_s).callbacks.append(self._arrival)

    def _arrival(self, _event: simpy.Event) -> None:
        self._offer(self.next_size(), self.env.now)

    def _offer(self, size: int, created: float) -> None:
        if self.uploader.offer(self.seq, size, created) is Offer.BLOCKED:
            self._held = (size, created)
            self.uploader.space_freed().callbacks.append(self._retry)
            return
        self.seq += 1
        gap = float(self.rng.exponential(self.period_s)) if self.poisson else self.period_s
        if self.env.now + gap < self.stop_s:
            self.env.timeout(gap).callbacks.append(self._arrival)

    def _retry(self, _event: simpy.Event) -> None:
        held, self._held = self._held, None
        if held is not None:
            self._offer(*held)
