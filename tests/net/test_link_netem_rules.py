"""The link's rules where the README states netem's or Mahimahi's: drop-tail per packet, netem's
rate-plus-jitter formula, and bytes counted as served when the bottleneck serves them."""

import numpy as np
import pytest

from simulator.net.config import JitterDistribution, LinkConfig
from simulator.net.delay import DelaySampler
from simulator.net.link import Fate, Link
from simulator.rng import component_rng
from tests.net.helpers import scenario, simulate


def test_byte_limited_drop_tail_admits_the_short_last_fragment_that_fits():
    """bfifo / Mahimahi droptail take each packet that fits: after the full 1500-byte packets that
    do not, the 220-byte last fragment still fits in the 919 bytes left, and uses capacity."""
    link = Link(LinkConfig(bandwidth_mbps=8, queue={"bytes": 10_000}, loss_unit="packet"), 1, "up", 100)
    assert link.transmit(0.0, 9_081) == (Fate.DELIVERED, pytest.approx(0.009081, abs=1e-12))
    assert link.transmit(0.0, 3_220)[0] is Fate.QUEUE_FULL  # 1500 + 1500 + 220: only the 220 fit
    assert link.backlog_bytes(0.0) == pytest.approx(9_301)
    assert link.transmit(0.0, 700)[0] is Fate.QUEUE_FULL  # 699 bytes free
    fate, arrival = link.transmit(0.0, 600)
    assert fate is Fate.DELIVERED and arrival == pytest.approx((9_081 + 220 + 600) / 1e6, abs=1e-12)
    assert link.bytes_served_by(1.0) == 9_901


def test_byte_limited_drop_tail_full_packets_then_last_fragment_in_order():
    """4,613 bytes (three full packets + 113) into 3,700 free bytes: two full packets fit, the third
    does not, the 113-byte fragment does."""
    link = Link(LinkConfig(bandwidth_mbps=8, queue={"bytes": 10_000}, loss_unit="packet"), 1, "up", 100)
    link.transmit(0.0, 6_300)
    assert link.transmit(0.0, 4_613)[0] is Fate.QUEUE_FULL
    assert link.backlog_bytes(0.0) == pytest.approx(6_300 + 3_000 + 113)


def test_message_unit_enters_a_byte_queue_whole_or_not_at_all():
    link = Link(LinkConfig(bandwidth_mbps=8, queue={"bytes": 10_000}), 1, "up", 100)
    link.transmit(0.0, 9_081)
    assert link.transmit(0.0, 3_220)[0] is Fate.QUEUE_FULL
    assert link.backlog_bytes(0.0) == pytest.approx(9_081)


def _netem_arrivals(sends, sizes, delays, rate_bytes_per_s):
    """netem (sch_netem.c, rate extension): time_to_send = max(now + delay, last) + tx_time."""
    last, out = -np.inf, []
    for now, size, delay in zip(sends, sizes, delays, strict=True):
        last = max(now + delay, last) + size / rate_bytes_per_s
        out.append(last)
    return np.array(out)


@pytest.mark.parametrize("distribution", [JitterDistribution.UNIFORM, JitterDistribution.PARETONORMAL])
def test_rate_limit_with_jitter_follows_netems_formula(distribution):
    """23 Mbit/s, 80 +/- 70 ms: every arrival is netem's time_to_send, so consecutive arrivals are at
    least one transmission time apart (none at the same instant)."""
    config = LinkConfig(
        bandwidth_mbps=23, delay_ms=80, jitter_ms=70, jitter_distribution=distribution, queue={"bytes": 10**12}
    )
    link = Link(config, 5, "up", 1e4)
    # the same delays the link draws: its own seeded stream, replayed
    delays = DelaySampler(0.080, 0.070, distribution, 0.0, component_rng(5, "up", "delay"))
    offers = np.random.default_rng(2)
    sends = np.cumsum(offers.exponential(0.02, 6000))
    sizes = offers.integers(200, 60_000, 6000)
    arrivals = np.array([link.transmit(float(t), int(b))[1] for t, b in zip(sends, sizes, strict=True)])
    rate = 23e6 / 8
    expected = _netem_arrivals(sends, sizes, [delays.sample() for _ in sends], rate)
    assert np.abs(arrivals - expected).max() < 1e-9
    gaps = np.diff(arrivals)
    assert np.all(gaps >= sizes[1:] / rate - 1e-9)


def test_served_bytes_do_not_grow_during_an_outage():
    config = LinkConfig(bandwidth_mbps=8, queue={"bytes": 10**7}, outages={"windows_s": [[1.0, 3.0]]})
    link = Link(config, 1, "up", 100)
    link.transmit(0.5, 3_000_000)  # 3 s of service at 1 MB/s: 0.5 s before the outage, 2.5 s after
    assert link.bytes_served_by(0.75) == pytest.approx(250_000)
    assert link.bytes_served_by(1.0) == link.bytes_served_by(2.99) == pytest.approx(500_000)
    assert link.bytes_served_by(4.0) == pytest.approx(1_500_000)
    assert link.bytes_served_by(10.0) == 3_000_000


def test_served_bytes_in_the_timeseries_are_flat_in_an_outage():
    s = scenario(
        duration_s=40,
        synthetic={"rate_hz": 2.0, "mean_size_mb": 0.5, "random_phase": False},
        link={"uplink": {"bandwidth_mbps": 20, "queue": {"bytes": 10**9}, "outages": {"windows_s": [[10, 25]]}}},
        output={"timeseries_interval_s": 0.5},
    )
    out = simulate(s)
    trace = out.link_trace
    t, served = np.array(trace.t_s), np.array(trace.served_bytes)
    inside = (t >= 10.0) & (t <= 25.0)
    assert served[inside].max() == served[inside].min()  # nothing served while off
    assert np.all(np.diff(served) >= 0)
    uplink = out.uplinks["uplink/0"]
    admitted = uplink.stats.bytes_admitted
    assert admitted > 40 * 2 * 0.5e6  # retransmissions of copies whose ACK timed out in the outage
    assert served[-1] <= uplink.bytes_served <= admitted  # (a resent copy may still be on the link at the end)


@pytest.mark.parametrize("queue", [{"packets": 1000}, {"bytes": 10_000_000}, {"packets": 3}])
@pytest.mark.parametrize("bandwidth_mbps", [1.0, 7.0])
def test_backlog_and_served_bytes_before_a_jittered_join_count_what_is_still_in_service(queue, bandwidth_mbps):
    """With jitter the delay comes before the bottleneck: a message sent at `now` meets the queue
    later, and the queue is drained to that moment. Readings at `now` must still count the earlier
    messages the bottleneck has not finished (an independent FIFO reference: service starts at
    max(join, previous end) and takes size / rate)."""
    config = LinkConfig(bandwidth_mbps=bandwidth_mbps, delay_ms=50, jitter_ms=20, queue=queue)
    link = Link(config, 3, "up", 1e4)
    rate = bandwidth_mbps * 1e6 / 8
    rng = np.random.default_rng(7)
    sends = np.cumsum(rng.uniform(0.001, 0.08, 300))
    sizes = rng.integers(200, 20_000, 300)
    services: list[tuple[float, float]] = []  # (start, end) of service, admitted messages
    last_join = -np.inf
    delays = DelaySampler(0.050, 0.020, config.jitter_distribution, 0.0, component_rng(3, "up", "delay"))
    for now, size in zip(sends, sizes, strict=True):
        fate, _ = link.transmit(float(now), int(size))
        join = max(now + delays.sample(), last_join)
        last_join = join
        if fate is not Fate.QUEUE_FULL:
            start = max(join, services[-1][1]) if services else join
            services.append((start, start + size / rate))
        served = sum(min(end, now) - start for start, end in services if start < now)
        assert link.bytes_served_by(float(now)) == pytest.approx(served * rate, abs=1e-6)
        assert link.bytes_served_by(float(now)) <= link.capacity_bytes(0.0, float(now)) + 1e-6
        in_service = sum(end - max(start, now) for start, end in services if end > now)
        assert link.backlog_bytes(float(now)) == pytest.approx(in_service * rate, abs=1e-6)
