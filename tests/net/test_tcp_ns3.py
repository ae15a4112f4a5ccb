"""The TCP model against ns-3 3.44 on a subset of the reference grid (the whole grid: `make bench`,
benchmarks/bench_tcp.py). Criteria: simulator/net/tcp_validation.py."""

import pytest

from simulator.net import tcp_validation as v

SUBSET = [
    (100, 300, 0.0),  # slow start of each keyframe after idle, no loss
    (10, 0.25, 0.0),  # link-limited, no loss
    (20, 100, 0.01),  # the Mathis regime: 21.5 of 114 keyframes by 60 s
    (20, 0.25, 0.1),  # timeouts dominate at a tiny RTT
    (100, 100, 0.1),  # collapse: 3 keyframes by 60 s
]


@pytest.fixture(scope="module")
def reference(shared_data):
    if not (v.reference_dir() / "results").is_dir():
        pytest.fail(f"ns-3 reference results not found under {v.reference_dir()}")
    return v.reference_dir()


@pytest.mark.parametrize("case", SUBSET, ids=[v.case_name(*c) for c in SUBSET])
def test_tcp_model_matches_ns3(reference, case):
    c = v.compare(*case, seeds=2)
    assert c.count_ok(), (c.model["received_by_60s"], c.ns3["received_by_60s"])
    assert c.latency_ok(), (c.model["p50_s"], c.ns3["p50_s"])
    assert c.waiting_ok(), (c.model["max_waiting"], c.ns3["max_waiting"])
