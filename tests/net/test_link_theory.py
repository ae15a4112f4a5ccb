"""Links against queueing theory and trace arithmetic (exact where theory is exact)."""

import math

import numpy as np
import pytest

from simulator.net.config import LinkConfig, QueueLimit, TraceConfig
from simulator.net.link import Fate, Link
from simulator.net.service_curve import MahimahiCurve
from simulator.net.traces import read_mahimahi
from tests.net.helpers import scenario, simulate

MB = 1_000_000


def test_dd1_latency_is_transmission_plus_propagation_exactly():
    """D/D/1 below capacity: no waiting; every keyframe's round trip is tx + d_up + d_down."""
    s = scenario(
        synthetic={"rate_hz": 2.0, "mean_size_mb": 0.5, "random_phase": False},
        link={"uplink": {"bandwidth_mbps": 10, "delay_ms": 20}, "downlink": {"delay_ms": 5}},
        protocol={"ack_size_bytes": 64},
    )
    out = simulate(s)
    records = out.records()
    assert len(records) == 120  # arrivals at 0, 0.5, ..., 59.5 (sources stop at 60 s)
    tx = 0.5 * MB * 8 / 10e6
    for r in records:
        assert r.inserted_s - r.created_s == pytest.approx(tx + 0.020, abs=1e-9)
        assert r.acked_s - r.created_s == pytest.approx(tx + 0.025, abs=1e-9)
        assert r.attempt_fates == [Fate.DELIVERED]


def test_md1_mean_waiting_time_matches_pollaczek_khinchine():
    """M/D/1: W_q = rho / (2 mu (1 - rho)). Window and buffers large so the link is the only queue."""
    rate_hz, size_mb, bw = 1.9, 0.5, 10.0
    s = scenario(
        duration_s=20000,
        seed=3,
        synthetic={"arrival": "poisson", "rate_hz": rate_hz, "mean_size_mb": size_mb},
        link={"uplink": {"bandwidth_mbps": bw, "queue": {"bytes": 10**12}}},
        protocol={"window": 100000, "ack_timeout_ms": 10**7, "max_timeout_ms": 10**7, "budget_mb": 10**6},
        output={"timeseries_interval_s": 1000, "write_messages": False},
    )
    out = simulate(s)
    service = size_mb * MB * 8 / (bw * 1e6)
    rho = rate_hz * service
    expected_wait = rho * service / (2 * (1 - rho))
    waits = np.array([r.inserted_s - r.created_s - service for r in out.records()])
    assert waits.size > 35000
    assert waits.min() >= -1e-9
    assert waits.mean() == pytest.approx(expected_wait, rel=0.05)


@pytest.mark.parametrize("offered_mbps,capacity_mbps", [(4.0, 10.0), (20.0, 10.0)])
def test_delivered_throughput_is_min_of_offered_and_capacity(offered_mbps, capacity_mbps):
    link = Link(LinkConfig(bandwidth_mbps=capacity_mbps, queue=QueueLimit(bytes=20 * MB)), 1, "up", 1000)
    size = 100_000
    gap = size * 8 / (offered_mbps * 1e6)
    arrivals = []
    t = 0.0
    while t < 200.0:
        fate, arrival = link.transmit(t, size)
        if fate is Fate.DELIVERED:
            arrivals.append(arrival)
        t += gap
    window = [a for a in arrivals if 50.0 <= a < 150.0]  # steady state
    throughput_mbps = len(window) * size * 8 / 100.0 / 1e6
    assert throughput_mbps == pytest.approx(min(offered_mbps, capacity_mbps), rel=0.01)


def test_mahimahi_trace_capacity_is_opportunities_times_1500(shared_data):
    path = shared_data / "traces/mahimahi/TMobile-LTE-short.up"
    opps = read_mahimahi(path)
    curve = MahimahiCurve(opps)
    period_s = opps[-1] / 1000.0
    assert curve.bytes_by(period_s) == opps.size * 1500
    assert curve.bytes_by(3 * period_s) == 3 * opps.size * 1500  # the trace loops
    # A backlogged link over the trace delivers exactly that much in one period.
    link = Link(
        LinkConfig(trace=TraceConfig(format="mahimahi", path=path), queue=QueueLimit(bytes=10**12)), 1, "up", 1e4
    )
    size = 15_000  # 10 opportunities per message
    n = math.ceil(opps.size * 1500 / size) + 50
    arrivals = [link.transmit(0.0, size)[1] for _ in range(n)]
    delivered_in_period = sum(1 for a in arrivals if a <= period_s) * size
    assert delivered_in_period == pytest.approx(opps.size * 1500, abs=size)
    assert opps.size * 1500 * 8 / period_s / 1e6 == pytest.approx(13.3, abs=0.1)  # Mbit/s of this trace


def test_mahimahi_single_opportunity_file_is_12_mbps(tmp_path):
    trace = tmp_path / "12mbps"
    trace.write_text("1\n")
    curve = MahimahiCurve(read_mahimahi(trace))
    assert curve.mean_rate_bytes_per_s * 8 == 12e6
    assert curve.time_for(1500) == 0.001
    assert curve.time_for(1501) == 0.002


def test_outage_queue_rises_by_rate_times_duration_then_drains_at_spare_capacity():
    rate_hz, size_mb, bw, outage = 1.9, 0.5, 10.0, (20.0, 50.0)
    s = scenario(
        duration_s=300,
        seed=2,
        synthetic={"rate_hz": rate_hz, "mean_size_mb": size_mb, "random_phase": False},
        link={"uplink": {"bandwidth_mbps": bw, "queue": {"bytes": 10**10}, "outages": {"windows_s": [list(outage)]}}},
        protocol={"window": 4, "ack_timeout_ms": 10**6, "max_timeout_ms": 10**6},
        output={"timeseries_interval_s": 10},
    )
    out = simulate(s)
    trace = np.array(out.agents[0].queue_trace)
    t, q = trace[:, 0], trace[:, 1]
    peak = q[(t >= outage[0]) & (t <= outage[1] + 0.001)].max()
    assert peak == pytest.approx(rate_hz * (outage[1] - outage[0]), abs=2)
    spare_kf_per_s = bw * 1e6 / 8 / (size_mb * MB) - rate_hz
    expected_drain_s = peak / spare_kf_per_s
    after = (t > outage[1]) & (q <= 1)
    drained_at = t[after][0]
    assert drained_at - outage[1] == pytest.approx(expected_drain_s, rel=0.1)
    assert all(r.status == "acked" for r in out.records())


def test_bytes_served_are_counted_at_departure():
    """3 MB admitted at once on a 1 MB/s link: 1 MB has left after 1 s, all of it after 3 s; never
    more than the link could serve (so utilisation cannot exceed 1)."""
    link = Link(LinkConfig(bandwidth_mbps=8, queue=QueueLimit(bytes=10 * MB)), 1, "up", 100)
    for _ in range(3):
        assert link.transmit(0.0, MB)[0] is Fate.DELIVERED
    assert link.stats.bytes_admitted == 3 * MB
    assert link.bytes_served_by(1.0) == pytest.approx(MB)
    assert link.bytes_served_by(2.5) == pytest.approx(2.5 * MB)
    assert link.bytes_served_by(10.0) == 3 * MB
    for t in (0.5, 1.0, 2.0, 3.0, 9.0):
        assert link.bytes_served_by(t) <= link.capacity_bytes(0.0, t) + 1e-6
