"""Loss models with netem's semantics, per message or per packet of a fragmented message.

Per packet, a message of n packets is lost if any packet is: for Bernoulli that is closed form,
1 - (1 - p)^n; for Gilbert-Elliott it is the product of n 2x2 step matrices (exact, one draw),
so a 334-packet keyframe costs one matrix power, not 334 draws.
"""

from abc import ABC, abstractmethod
from collections.abc import Callable
from functools import lru_cache, partial

import numpy as np

from simulator.net.config import BernoulliLoss, GilbertElliottLoss, LossConfig, NoLoss
from simulator.net.random_stream import UniformStream, uniform_stream

GOOD, BAD = 0, 1


class LossModel(ABC):
    @abstractmethod
    def lost(self, n_packets: int) -> bool:
        """Draw whether a unit made of `n_packets` packets is lost (n = 1 for message-level loss)."""

    def message_losses(self) -> Callable[[], bool]:
        """Draws of `lost(1)`, for links that lose whole messages (a model may draw them faster)."""
        return partial(self.lost, 1)

    @property
    @abstractmethod
    def stationary_loss_rate(self) -> float:
        """The long-run fraction of lost packets."""


class NoLossModel(LossModel):
    def lost(self, n_packets: int) -> bool:
        return False

    @property
    def stationary_loss_rate(self) -> float:
        return 0.0


class BernoulliModel(LossModel):
    def __init__(self, rate: float, rng: np.random.Generator) -> None:
        self.rate = rate
        self._rng = rng
        self._uniforms: UniformStream = uniform_stream(rng)

    def lost(self, n_packets: int) -> bool:
        if self.rate == 0.0:
            return False
        p_lost = self.rate if n_packets == 1 else 1.0 - (1.0 - self.rate) ** n_packets
        return self._uniforms() < p_lost

    def message_losses(self) -> Callable[[], bool]:
        rate = self.rate
        return uniform_stream(self._rng, lambda u: u < rate)  # the same test as lost(1), a block at a time

    @property
    def stationary_loss_rate(self) -> float:
        return self.rate


class GilbertElliottModel(LossModel):
    """Start Good; per packet: lose with the current state's probability, then maybe switch state."""

    def __init__(self, p: float, r: float, loss_in_bad: float, loss_in_good: float, rng: np.random.Generator):
        self.p, self.r = p, r
        self.loss_in_bad, self.loss_in_good = loss_in_bad, loss_in_good
        self.state = GOOD
        self._uniforms = uniform_stream(rng)
        self.transition = np.array([[1 - p, p], [r, 1 - r]])
        keep = np.array([1 - loss_in_good, 1 - loss_in_bad])
        self.deliver_step = keep[:, None] * self.transition  # P(delivered and next state | state)

    @lru_cache(maxsize=64)  # noqa: B019 - one model per link, a handful of distinct packet counts
    def _powers(self, n_packets: int) -> tuple[np.ndarray, np.ndarray]:
        return (
            np.linalg.matrix_power(self.deliver_step, n_packets),
            np.linalg.matrix_power(self.transition, n_packets),
        )

    def lost(self, n_packets: int) -> bool:
        u = self._uniforms
        if n_packets == 1:
            loss_p = self.loss_in_good if self.state == GOOD else self.loss_in_bad
            is_lost = u() < loss_p
            switch = self.p if self.state == GOOD else self.r
            if u() < switch:
                self.state = 1 - self.state
            return is_lost
        delivered, moved = self._powers(n_packets)
        row_delivered, row_all = delivered[self.state], moved[self.state]
        p_delivered = float(row_delivered.sum())
        is_lost = u() >= p_delivered
        end = row_all - row_delivered if is_lost else row_delivered  # joint P(outcome, end state)
        total = float(end.sum())
        self.state = BAD if total > 0 and u() < float(end[BAD]) / total else GOOD
        return is_lost

    @property
    def stationary_loss_rate(self) -> float:
        pi_bad = self.p / (self.p + self.r)
        return pi_bad * self.loss_in_bad + (1 - pi_bad) * self.loss_in_good


def make_loss_model(config: LossConfig, rng: np.random.Generator) -> LossModel:
    if isinstance(config, NoLoss):
        return NoLossModel()
    if isinstance(config, BernoulliLoss):
        return BernoulliModel(config.rate, rng)
    if isinstance(config, GilbertElliottLoss):
        return GilbertElliottModel(config.p, config.r_effective, config.loss_in_bad, config.loss_in_good, rng)
    raise TypeError(f"unknown loss config {config!r}")
