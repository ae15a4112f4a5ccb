"""Every README promise about a link's queue and service against the independent packet-level
reference (netem_reference.py), on cases the other tests do not use: rates, MTUs, packet and byte
limits, both loss units, outages, two Mahimahi traces no other test reads, shared cells and
resends through full queues."""

import math

import numpy as np
import pytest

from simulator.net.config import LinkConfig, TraceConfig
from simulator.net.link import Fate, Link
from simulator.net.traces import read_mahimahi
from tests.net.helpers import scenario, simulate
from tests.net.netem_reference import ReferenceLink

CASES = {
    "0.25mbps_mtu576_pkt5": {"bandwidth_mbps": 0.25, "mtu_bytes": 576, "queue": {"packets": 5}, "delay_ms": 3},
    "3mbps_mtu1500_bytes50k_packet_unit": {
        "bandwidth_mbps": 3, "queue": {"bytes": 50_000}, "loss_unit": "packet", "delay_ms": 40,
    },
    "23mbps_mtu9000_pkt40": {"bandwidth_mbps": 23, "mtu_bytes": 9000, "queue": {"packets": 40}, "delay_ms": 12},
    "100mbps_bytes3000_packet_unit": {"bandwidth_mbps": 100, "queue": {"bytes": 3000}, "loss_unit": "packet"},
    "7mbps_pkt30_outages_packet_unit": {
        "bandwidth_mbps": 7, "queue": {"packets": 30}, "loss_unit": "packet", "delay_ms": 5,
        "outages": {"windows_s": [[0.7, 1.9], [3.0, 3.05], [5.2, 8.0]]},
    },
    "no_rate_outages_pkt12_packet_unit": {
        "queue": {"packets": 12}, "loss_unit": "packet", "delay_ms": 20,
        "outages": {"windows_s": [[1.0, 2.5], [6.0, 6.5]]},
    },
}
TRACES = ("Verizon-EVDO-driving.up", "Verizon-LTE-short.up")


def offers(seed: int, n: int, mean_gap_s: float, max_bytes: int) -> list[tuple[float, int]]:
    """Bursts and gaps: the queue fills, overflows and drains."""
    rng = np.random.default_rng(seed)
    t, out = 0.0, []
    for _ in range(n):
        t += float(rng.exponential(mean_gap_s)) if rng.random() < 0.7 else 0.0  # 30 % sent at once
        out.append((t, int(rng.integers(1, max_bytes))))
    return out


def reference_for(config: LinkConfig, opportunities_ms: list[int] | None = None) -> ReferenceLink:
    return ReferenceLink(
        mtu=config.mtu_bytes,
        rate_bytes_per_s=config.bandwidth_mbps * 1e6 / 8 if config.bandwidth_mbps else None,
        opportunities_ms=opportunities_ms,
        limit_packets=config.queue.limit_packets,
        limit_bytes=config.queue.bytes,
        delay_s=config.delay_ms / 1000.0,
        outages=[tuple(w) for w in config.outages.windows_s],
        per_packet=config.loss_unit == "packet",
    )


def assert_same(link: Link, ref: ReferenceLink, sends: list[tuple[float, int]]) -> dict[str, int]:
    fates = {"delivered": 0, "queue_full": 0}
    for i, (t, size) in enumerate(sends):
        fate, arrival = link.transmit(t, size)
        want, want_arrival = ref.send(t, size)
        assert fate.name.lower() == want, (i, t, size)
        if fate is Fate.DELIVERED:
            assert arrival == pytest.approx(want_arrival, abs=1e-9), (i, t, size)
        fates[want] += 1
    return fates


@pytest.mark.parametrize("name", CASES)
def test_link_agrees_with_the_packet_level_reference(name):
    config = LinkConfig.model_validate(CASES[name])
    link = Link(config, 1, "up", 1e4)
    ref = reference_for(config)
    rate = config.bandwidth_mbps or 50.0
    max_bytes = min(30_000, 2 * (config.queue.bytes or 10**9))
    gap = max_bytes / 2 * 8 / (rate * 1e6) / 1.5  # offered about 1.5 x the rate (0.3 x with bursts)
    fates = assert_same(link, ref, offers(7, 1500, gap, max_bytes))
    assert fates["delivered"] > 100 and fates["queue_full"] > 20  # both sides of the limit were exercised


@pytest.mark.parametrize("trace", TRACES)
@pytest.mark.parametrize("queue", [{"packets": 25}, {"bytes": 40_000}])
def test_mahimahi_traces_agree_with_the_reference(shared_data, trace, queue):
    path = shared_data / "traces/mahimahi" / trace
    config = LinkConfig.model_validate({
        "trace": TraceConfig(format="mahimahi", path=path), "queue": queue, "loss_unit": "packet", "delay_ms": 25,
        "outages": {"windows_s": [[2.0, 3.5]]},
    })
    link = Link(config, 1, "up", 1e4)
    opportunities = read_mahimahi(path)
    rate = opportunities.size * 1500 / (opportunities[-1] / 1000.0)  # the trace's mean, bytes/s
    ref = reference_for(config, opportunities.tolist())
    fates = assert_same(link, ref, offers(3, 2500, 4500 / rate / 1.5, 9000))
    assert fates["delivered"] > 200 and fates["queue_full"] > 20


def test_a_shared_cell_with_resends_through_a_full_queue_agrees_with_the_reference():
    """Three agents on one uplink with a small queue and short T_ack: copies refused by the full
    queue are resent by the timer. Every attempt's fate and every keyframe's first arrival equal
    the reference fed with all attempts in the order they were made."""
    uplink = {"bandwidth_mbps": 6, "queue": {"packets": 300}, "delay_ms": 15, "mtu_bytes": 1400}
    s = scenario(
        agents=3, duration_s=30, synthetic={"rate_hz": 1.9, "mean_size_mb": 0.3},
        link={"uplink": uplink, "downlink": {"delay_ms": 5}, "agents_per_cell": 3},
        protocol={"ack_timeout_ms": 450, "window": 2}, drain_s=30, cloud={"ack_delay_ms": 0},
    )
    out = simulate(s)
    records = [r for a in out.agents.values() for r in a.records]
    attempts = sorted(
        (t, r.agent, k, r) for r in records for k, t in enumerate(r.attempt_times)
    )  # (T_ack 450 ms: no resend at the very instant another agent's ACK frees a slot)
    ref = reference_for(LinkConfig.model_validate(uplink))
    first = {}
    for t, _, k, r in attempts:
        want, arrival = ref.send(t, r.size_bytes)
        assert Fate(r.attempt_fates[k]).name.lower() == want
        if want == "delivered" and (r.agent, r.seq) not in first:
            first[(r.agent, r.seq)] = arrival
    refused = sum(f == Fate.QUEUE_FULL for r in records for f in r.attempt_fates)
    assert refused > 10 and sum(len(r.attempt_times) > 1 for r in records) > 10
    for r in records:
        if r.inserted_s is not None:
            assert r.inserted_s == pytest.approx(first[(r.agent, r.seq)], abs=1e-9)
        else:  # never delivered, or only after the run's end
            assert first.get((r.agent, r.seq), math.inf) >= out.end_s
