"""Protocol invariants under random links (hypothesis)."""

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from simulator.experiment.metrics import run_metrics
from simulator.net.config import LinkConfig
from simulator.net.link import Fate, Link
from tests.net.helpers import scenario, simulate


@st.composite
def links(draw):
    link: dict = {}
    if draw(st.booleans()):
        link["bandwidth_mbps"] = draw(st.floats(0.5, 50))
    link["delay_ms"] = draw(st.floats(0, 400))
    if draw(st.booleans()):
        link["jitter_ms"] = draw(st.floats(0, 300))
        link["jitter_distribution"] = draw(st.sampled_from(["uniform", "normal", "pareto", "paretonormal"]))
        link["jitter_correlation"] = draw(st.sampled_from([0.0, 0.5]))
    loss = draw(st.sampled_from(["none", "bernoulli", "gilbert_elliott"]))
    if loss == "bernoulli":
        link["loss"] = {"model": "bernoulli", "rate": draw(st.floats(0, 0.4))}
    elif loss == "gilbert_elliott":
        link["loss"] = {"model": "gilbert_elliott", "p": draw(st.floats(0.01, 0.3)), "r": draw(st.floats(0.1, 0.9))}
    link["loss_unit"] = draw(st.sampled_from(["message", "packet"]))
    if draw(st.booleans()):
        start = draw(st.floats(0, 15))
        link["outages"] = {"windows_s": [[start, start + draw(st.floats(0.5, 10))]]}
    if draw(st.booleans()):
        link["outages"] = {**link.get("outages", {}), "random": {"mean_on_s": 5.0, "mean_off_s": 1.0}}
    if draw(st.booleans()):
        link["queue"] = draw(st.sampled_from([{"packets": 400}, {"bytes": 2_000_000}, {"packets": 5000}]))
    link["corrupt_rate"] = draw(st.sampled_from([0.0, 0.05]))
    return link


@st.composite
def scenarios(draw):
    agents = draw(st.integers(1, 3))
    protocol = {
        "window": draw(st.integers(1, 6)),
        "ack_timeout_ms": draw(st.floats(100, 2000)),
        "budget_mb": draw(st.floats(0.6, 8)),
        "policy": draw(st.sampled_from(["block", "drop_oldest", "drop_newest"])),
        "max_retries": draw(st.sampled_from([None, 1, 3])),
    }
    protocol["max_timeout_ms"] = protocol["ack_timeout_ms"] * 4
    if draw(st.booleans()):
        protocol["max_queue_keyframes"] = draw(st.integers(1, 10))
    return scenario(
        seed=draw(st.integers(0, 2**16)),
        agents=agents,
        duration_s=draw(st.floats(3, 25)),
        drain_s=draw(st.floats(0, 20)),
        synthetic={
            "arrival": draw(st.sampled_from(["periodic", "poisson"])),
            "rate_hz": draw(st.floats(0.5, 6)),
            "mean_size_mb": draw(st.floats(0.01, 0.6)),
            "std_size_mb": draw(st.sampled_from([0.0, 0.05])),
            "size_distribution": draw(st.sampled_from(["constant", "normal", "lognormal"])),
        },
        link={
            "uplink": draw(links()),
            "downlink": draw(links()),
            "agents_per_cell": draw(st.sampled_from([None, agents])),
        },
        protocol=protocol,
        output={"timeseries_interval_s": 2.0},
    )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios())
def test_every_keyframe_is_accounted_for_and_bounds_hold(s):
    out = simulate(s)
    budget = int(s.protocol.budget_mb * 1e6)
    for up in out.agents.values():
        for r in up.records:
            assert (r.acked_s is not None) + (r.dropped_s is not None) <= 1
            assert r.status in ("acked", "queued", "dropped")
            if r.status == "acked":
                assert r.inserted_s is not None
            if r.status == "dropped":
                assert r.drop_reason
        stats = up.uploader
        statuses = [r.status for r in up.records]
        assert (
            stats.generated
            == len(up.records)
            == statuses.count("acked") + statuses.count("dropped") + statuses.count("queued")
        )
        assert statuses.count("queued") == up.queue_trace[-1][1]  # Q_t at the end
        assert stats.acked == statuses.count("acked")
        # each first insert stamps its own record once: a keyframe inserted twice would break this
        assert up.inbox.inserted == sum(r.inserted_s is not None for r in up.records)
        assert up.duplicates_inserted == 0
        for _, q, queue_bytes, _ in up.queue_trace:
            assert queue_bytes <= budget
            if s.protocol.max_queue_keyframes is not None:
                assert q <= s.protocol.max_queue_keyframes
        seqs = [r.seq for r in up.records]
        assert len(set(seqs)) == len(seqs)
    metrics = run_metrics(out)
    assert metrics["duplicates_inserted"] == 0
    assert metrics["keyframes_inserted"] == sum(r.inserted_s is not None for r in out.records())
    for link in metrics["links"].values():  # served bytes are counted at departure
        if link.get("utilisation") is not None:
            assert link["utilisation"] <= 1.0 + 1e-12


@settings(max_examples=15, deadline=None)
@given(scenarios())
def test_same_scenario_and_seed_give_identical_metrics(s):
    first = run_metrics(simulate(s))
    second = run_metrics(simulate(s))
    assert first == second


@settings(max_examples=100, deadline=None)
@given(
    st.floats(0.1, 100),
    st.floats(0, 500),
    st.lists(st.tuples(st.floats(0, 0.5), st.integers(1, 400_000)), min_size=2, max_size=60),
    st.sampled_from([None, 1.0]),
)
def test_fifo_order_without_jitter(bandwidth, delay, sends, outage_start):
    """No jitter: messages arrive in the order they were sent (rate-limited or not)."""
    outages = {"windows_s": [[outage_start, outage_start + 2.0]]} if outage_start is not None else {}
    link = Link(
        LinkConfig(bandwidth_mbps=bandwidth, delay_ms=delay, queue={"bytes": 10**9}, outages=outages), 1, "u", 100
    )
    t, arrivals = 0.0, []
    for gap, size in sends:
        t += gap
        fate, arrival = link.transmit(t, size)
        assert fate is Fate.DELIVERED
        arrivals.append(arrival)
    assert arrivals == sorted(arrivals)
