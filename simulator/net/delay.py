"""Propagation delay with jitter, with the semantics of Linux netem (`tc qdisc ... netem delay T J`).

- uniform (netem's default when no distribution is named): T + J * (2u - 1), u uniform on [0, 1);
- normal: T + J * z, z standard normal;
- pareto: netem's table, T + J * (u^(-1/3) - 1.5) * 4/3 (alpha = 3, mean 0), clipped at 4 like the
  table's int16 range;
- paretonormal: T + J * (z + 3 * pareto) / 4, the normal and Pareto parts drawn independently as
  netem's table generator does.
- correlation c: the uniform draw is smoothed, u_n = (1 - c) * U_n + c * u_(n-1), as in netem.
  This biases the marginal distribution (it narrows towards the mean), exactly as netem's does.
Negative results are clamped to zero.
"""

from statistics import NormalDist

import numpy as np

from simulator.net.config import JitterDistribution
from simulator.net.random_stream import UniformStream, uniform_stream

_STANDARD_NORMAL = NormalDist()
_PARETO_TABLE_MAX = 32767 / 8192  # netem's table saturates at int16 max / NETEM_DIST_SCALE


def pareto_quantile(u: float) -> float:
    """netem's Pareto table entry for a uniform u in [0, 1): mean 0, std ~1.15."""
    x = (1.0 - u) ** (-1.0 / 3.0)
    return min((x - 1.5) * 4.0 / 3.0, _PARETO_TABLE_MAX)


def normal_quantile(u: float) -> float:
    u = min(max(u, 1e-12), 1.0 - 1e-12)
    return _STANDARD_NORMAL.inv_cdf(u)


class DelaySampler:
    def __init__(
        self,
        delay_s: float,
        jitter_s: float,
        distribution: JitterDistribution,
        correlation: float,
        rng: np.random.Generator,
    ) -> None:
        self.delay_s = delay_s
        self.jitter_s = jitter_s
        self.distribution = distribution
        self.correlation = correlation
        self._last_u = 0.5
        if jitter_s > 0 and distribution is JitterDistribution.UNIFORM and not correlation:
            # the common case: the same formula as sample() below, computed a block of draws at a time
            self.sample = uniform_stream(rng, self._uniform_block)  # type: ignore[method-assign]
        else:
            self._uniforms: UniformStream = uniform_stream(rng)

    def _uniform_block(self, u: np.ndarray) -> np.ndarray:
        return np.maximum(self.delay_s + self.jitter_s * (2.0 * u - 1.0), 0.0)

    def sample(self) -> float:
        if self.jitter_s == 0.0:
            return self.delay_s
        u = self._uniforms()
        if self.correlation:
            u = (1.0 - self.correlation) * u + self.correlation * self._last_u
            self._last_u = u
        dist = self.distribution
        if dist is JitterDistribution.UNIFORM:
            offset = 2.0 * u - 1.0
        elif dist is JitterDistribution.NORMAL:
            offset = normal_quantile(u)
        elif dist is JitterDistribution.PARETO:
            offset = pareto_quantile(u)
        else:
            offset = (normal_quantile(u) + 3.0 * pareto_quantile(self._uniforms())) / 4.0
        value = self.delay_s + self.jitter_s * offset
        return value if value > 0.0 else 0.0
