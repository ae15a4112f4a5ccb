"""Loss and jitter models with netem's semantics."""

import numpy as np
import pytest

from simulator.net.config import (
    GilbertElliottLoss,
    JitterDistribution,
    LinkConfig,
    OutageConfig,
    RandomOutages,
)
from simulator.net.delay import DelaySampler, pareto_quantile
from simulator.net.link import Fate, Link
from simulator.net.loss import BernoulliModel, GilbertElliottModel
from simulator.net.outages import merge_windows, outage_windows, random_on_off_windows


def _rng(seed=0):
    return np.random.default_rng(seed)


@pytest.mark.parametrize("p,r,bad,good", [(0.05, 0.3, 1.0, 0.0), (0.01, 0.5, 0.8, 0.02), (0.2, None, 1.0, 0.0)])
def test_gilbert_elliott_stationary_loss_rate(p, r, bad, good):
    cfg = GilbertElliottLoss(p=p, r=r, loss_in_bad=bad, loss_in_good=good)
    model = GilbertElliottModel(cfg.p, cfg.r_effective, cfg.loss_in_bad, cfg.loss_in_good, _rng(1))
    n = 400_000
    lost = sum(model.lost(1) for _ in range(n))
    pi_bad = p / (p + cfg.r_effective)
    expected = pi_bad * bad + (1 - pi_bad) * good
    assert model.stationary_loss_rate == pytest.approx(expected)
    assert lost / n == pytest.approx(expected, abs=4 * np.sqrt(expected / n * 20) + 1e-3)


def test_gilbert_elliott_default_r_is_one_minus_p():
    assert GilbertElliottLoss(p=0.1).r_effective == pytest.approx(0.9)


def test_gilbert_elliott_packet_closed_form_matches_packet_by_packet():
    """A message of n packets lost iff any packet is: the matrix form equals n single steps."""
    p, r, bad, good, n, trials = 0.02, 0.25, 0.9, 0.01, 20, 40_000
    closed = GilbertElliottModel(p, r, bad, good, _rng(2))
    stepwise = GilbertElliottModel(p, r, bad, good, _rng(3))
    lost_closed = sum(closed.lost(n) for _ in range(trials)) / trials
    lost_steps = sum(any([stepwise.lost(1) for _ in range(n)]) for _ in range(trials)) / trials
    assert lost_closed == pytest.approx(lost_steps, abs=0.015)


def test_bernoulli_packet_loss_is_one_minus_survival_of_all_packets():
    model = BernoulliModel(0.01, _rng(4))
    trials = 50_000
    lost = sum(model.lost(50) for _ in range(trials)) / trials
    assert lost == pytest.approx(1 - 0.99**50, abs=0.01)


def test_loss_unit_packet_loses_large_messages_more_often():
    def loss_fraction(unit):
        link = Link(LinkConfig(loss={"model": "bernoulli", "rate": 0.001}, loss_unit=unit), 5, "up", 100)
        fates = [link.transmit(i * 0.01, 500_000)[0] for i in range(5000)]
        return sum(f is Fate.LOST for f in fates) / len(fates)

    assert loss_fraction("message") == pytest.approx(0.001, abs=0.002)
    assert loss_fraction("packet") == pytest.approx(1 - 0.999**334, abs=0.03)  # 334 packets of 1500 B


def test_uniform_jitter_is_netem_default_range():
    sampler = DelaySampler(0.3, 0.1, JitterDistribution.UNIFORM, 0.0, _rng(5))
    samples = np.array([sampler.sample() for _ in range(50_000)])
    assert samples.min() >= 0.2 and samples.max() < 0.4
    assert samples.mean() == pytest.approx(0.3, abs=0.002)
    assert samples.std() == pytest.approx(0.2 / np.sqrt(12), rel=0.02)


def test_normal_and_pareto_jitter_are_centred_on_the_delay():
    normal = DelaySampler(1.0, 0.1, JitterDistribution.NORMAL, 0.0, _rng(6))
    ns = np.array([normal.sample() for _ in range(50_000)])
    assert ns.mean() == pytest.approx(1.0, abs=0.003) and ns.std() == pytest.approx(0.1, rel=0.03)
    pareto = DelaySampler(1.0, 0.1, JitterDistribution.PARETO, 0.0, _rng(7))
    ps = np.array([pareto.sample() for _ in range(100_000)])
    assert ps.mean() == pytest.approx(1.0, abs=0.005)
    assert ps.min() >= 1.0 - 0.1 * 2 / 3 - 1e-9  # netem's table starts at (1 - 1.5) * 4/3
    assert pareto_quantile(0.0) == pytest.approx(-2 / 3)


def test_negative_delays_are_clamped_and_correlation_narrows_the_spread():
    wide = DelaySampler(0.01, 0.1, JitterDistribution.NORMAL, 0.0, _rng(8))
    assert min(wide.sample() for _ in range(5000)) == 0.0
    independent = DelaySampler(0.3, 0.2, JitterDistribution.UNIFORM, 0.0, _rng(9))
    correlated = DelaySampler(0.3, 0.2, JitterDistribution.UNIFORM, 0.75, _rng(9))
    a = np.array([independent.sample() for _ in range(20_000)])
    b = np.array([correlated.sample() for _ in range(20_000)])
    assert b.std() < a.std() * 0.6
    assert np.corrcoef(b[:-1], b[1:])[0, 1] > 0.6


def test_jitter_reorders_without_rate_limit_and_keeps_order_with_one():
    free = Link(LinkConfig(delay_ms=300, jitter_ms=200), 1, "up", 100)
    arrivals = [free.transmit(i * 0.01, 1000)[1] for i in range(500)]
    assert any(b < a for a, b in zip(arrivals, arrivals[1:], strict=False))
    limited = Link(LinkConfig(bandwidth_mbps=100, delay_ms=300, jitter_ms=200), 1, "up", 100)
    arrivals = [limited.transmit(i * 0.01, 1000)[1] for i in range(500)]
    assert all(b >= a for a, b in zip(arrivals, arrivals[1:], strict=False))


def test_random_outages_have_the_configured_mean_on_and_off():
    windows = random_on_off_windows(10.0, 2.0, 200_000.0, np.random.default_rng(1))
    offs = np.array([b - a for a, b in windows])
    ons = np.array([windows[i + 1][0] - windows[i][1] for i in range(len(windows) - 1)])
    assert offs.mean() == pytest.approx(2.0, rel=0.05)
    assert ons.mean() == pytest.approx(10.0, rel=0.05)


def test_fixed_and_random_windows_are_merged():
    assert merge_windows([(5, 8), (1, 3), (2, 4)]).tolist() == [[1, 4], [5, 8]]
    cfg = OutageConfig(windows_s=[(10, 20)], random=RandomOutages(mean_on_s=30, mean_off_s=5))
    merged = outage_windows(cfg, 500, np.random.default_rng(0))
    assert np.all(merged[1:, 0] > merged[:-1, 1])


def test_nothing_is_served_during_an_outage():
    link = Link(LinkConfig(bandwidth_mbps=8, outages={"windows_s": [[1.0, 3.0]]}), 1, "up", 100)
    fate, arrival = link.transmit(0.5, 1_000_000)  # needs 1 s at 1 MB/s: 0.5 s before, 0.5 s after
    assert fate is Fate.DELIVERED and arrival == pytest.approx(3.5)
    fate, arrival = link.transmit(3.6, 100_000)  # the link is idle again after 3.5 s
    assert arrival == pytest.approx(3.7)
    assert link.is_off(2.0) and not link.is_off(3.0)


def test_outage_without_rate_limit_holds_messages_until_it_ends_and_drops_beyond_the_limit():
    link = Link(LinkConfig(delay_ms=10, queue={"packets": 10}, outages={"windows_s": [[1.0, 3.0]]}), 1, "up", 100)
    assert link.transmit(0.5, 1500) == (Fate.DELIVERED, pytest.approx(0.51))
    assert link.transmit(1.5, 6000) == (Fate.DELIVERED, pytest.approx(3.01))  # 4 packets held
    assert link.backlog_packets(2.0) == 4 and link.backlog_bytes(2.0) == 6000
    assert link.transmit(2.0, 9000)[0] is Fate.DELIVERED  # 10 packets held: the limit
    assert link.transmit(2.5, 1500)[0] is Fate.QUEUE_FULL
    assert link.transmit(3.5, 1500) == (Fate.DELIVERED, pytest.approx(3.51))
    assert link.backlog_packets(3.5) == 0
