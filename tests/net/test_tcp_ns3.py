"""The TCP model (`stack: ns3`) against ns-3 3.44 on a subset of the reference grid and of the
NewReno / classic-recovery runs (the whole of both: `make bench`, benchmarks/bench_tcp.py).
Criteria: simulator/net/tcp_validation.py."""

import pytest

from simulator.net import tcp_validation as v

SUBSET = [
    (v.CUBIC_PRR, 100, 300, 0.0),  # slow start of each keyframe after idle, no loss
    (v.CUBIC_PRR, 10, 0.25, 0.0),  # link-limited, no loss
    (v.CUBIC_PRR, 20, 100, 0.01),  # the Mathis regime: 23.5 of 114 keyframes by 60 s
    (v.CUBIC_PRR, 20, 300, 0.01),  # spurious RTOs: ns-3 does not restart the timer at a fast retransmit
    (v.CUBIC_PRR, 10, 100, 0.05),  # RTOs take over: ~70 per agent, as in ns-3
    (v.CUBIC_PRR, 100, 100, 0.1),  # collapse: 3 keyframes by 60 s
    ("newreno_prr", 20, 100, 0.01),  # NewReno: half CUBIC's keyframes at 100 ms
    ("newreno_classic", 20, 100, 0.05),
    ("cubic_classic", 20, 100, 0.01),
]


@pytest.fixture(scope="module")
def reference(shared_data):
    if not (v.reference_dir() / "results").is_dir():
        pytest.fail(f"ns-3 reference results not found under {v.reference_dir()}")
    return v.reference_dir()


@pytest.mark.parametrize("case", SUBSET, ids=[f"{c[0]}_{v.case_name(*c[1:])}" for c in SUBSET])
def test_tcp_model_matches_ns3(reference, case):
    variant, rate, delay, loss = case
    c = v.compare(rate, delay, loss, seeds=2, variant=variant)
    assert c.count_ok(), (c.model["received_by_60s"], c.ns3["received_by_60s"])
    assert c.latency_ok(), (c.model["p50_s"], c.ns3["p50_s"])
    assert c.waiting_ok(), (c.model["max_waiting"], c.ns3["max_waiting"])
