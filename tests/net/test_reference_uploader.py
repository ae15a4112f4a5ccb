"""The real uploader (deferred work, an instant cloud's reaction computed at send time, one timer
heap) against a naive reference with a SimPy process per copy (reference_uploader.py), over random
small link-only scenarios: every keyframe's fate and times, Q_t's trace, the edge's and the cloud's
counters and the end of the run must be equal, float for float (both compute each time by the same
arithmetic, e.g. a deadline is `sent + timeout`, so any difference is a difference of behaviour)."""

import dataclasses

import pytest
import simpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from simulator.net.config import TimeoutMode
from simulator.net.link import Fate
from simulator.net.wakeup import Wakeup
from simulator.rng import component_rng
from simulator.system.fabric import EdgeMemory, NetworkFabric
from simulator.system.synthetic_source import SyntheticSource
from tests.net.helpers import scenario, simulate
from tests.net.reference_uploader import CLOUD_COUNTERS, run_reference
from tests.net.test_deferred_work import RECORD_FIELDS as RECORD_FIELDS_OF_DEFERRED
from tests.net.test_invariants import scenarios

RECORD_FIELDS = RECORD_FIELDS_OF_DEFERRED[1:]  # (the reference's agents hold their records: no agent field)


def summary(end_s, agents):
    """`agents`: agent -> (records, [(t_s, q, queue_bytes)], edge counters, cloud counters)."""
    return {
        "end_s": end_s,
        "agents": {
            a: {
                "records": [tuple(getattr(r, f) for f in RECORD_FIELDS) for r in records],
                "trace": trace,
                "edge": edge,
                "cloud": cloud,
            }
            for a, (records, trace, edge, cloud) in agents.items()
        },
    }


def real_summary(end_s, agents):
    """`agents`: the real run's AgentOutcome per agent."""
    return summary(
        end_s,
        {
            a: (
                agent.records,
                [(t, q, queue_bytes) for t, q, queue_bytes, _ in agent.queue_trace],
                dataclasses.asdict(agent.uploader),
                {k: getattr(agent.inbox, k) for k in CLOUD_COUNTERS},
            )
            for a, agent in agents.items()
        },
    )


def real_outcome(s):
    out = simulate(s)
    return real_summary(out.end_s, out.agents)


class FifoCloud:
    """A fake cloud (net.receiver.CloudIngest): it decodes one copy at a time, `service_s` each, in
    arrival order, and rejects a corrupted one (as system.cloud_server.BackendHost does, in simulated time)."""

    def __init__(self, env: simpy.Environment, service_s: float) -> None:
        self.env, self.service_s, self.free_at_s = env, service_s, 0.0

    def ingest(self, record, payload, corrupted, inbox) -> None:
        self.free_at_s = max(self.env.now, self.free_at_s) + self.service_s
        Wakeup(self.env, self.free_at_s, lambda _event: inbox.ingested(record, not corrupted), None)


def real_outcome_with_a_slow_cloud(s, service_s):
    """run_link_only's wiring, with a cloud that takes time (the uploader's system-mode path: no
    reaction at send time, every copy handled at its arrival, ACKs after the ingest)."""
    env = simpy.Environment()
    horizon_s = s.duration_s + s.drain_s
    fabric = NetworkFabric(
        env,
        s.agents,
        s.link,
        s.protocol,
        s.seed,
        horizon_s,
        {a: EdgeMemory(0, 0) for a in range(s.agents)},
        ingest={a: FifoCloud(env, service_s) for a in range(s.agents)},
        ack_delay_s=s.cloud.ack_delay_ms / 1000.0,
        run_reaches_s=s.duration_s,
    )
    for a, uploader in fabric.uploaders.items():
        SyntheticSource(env, s.synthetic, uploader, component_rng(s.seed, "source", a), s.duration_s)
    env.run(until=env.process(fabric.drained(s.duration_s, horizon_s)))
    return real_summary(env.now, fabric.agent_outcomes())


def reference_outcome(s, service_s=None):
    out = run_reference(s, service_s=service_s)
    return summary(out.end_s, {a: (k.records, k.trace, k.edge, k.cloud) for a, k in out.agents.items()})


def assert_same(s, service_s=None):
    if service_s is None:
        real, reference = real_outcome(s), reference_outcome(s)
    else:
        real, reference = real_outcome_with_a_slow_cloud(s, service_s), reference_outcome(s, service_s)
    for a, agent in real["agents"].items():
        ref = reference["agents"][a]
        for i, (mine, theirs) in enumerate(zip(agent["records"], ref["records"], strict=False)):
            assert mine == theirs, f"agent {a}, keyframe {i}: real {mine} != reference {theirs}"
        assert len(agent["records"]) == len(ref["records"])
        assert agent["edge"] == ref["edge"]
        assert agent["cloud"] == ref["cloud"]
        assert agent["trace"] == ref["trace"]
    assert real["end_s"] == reference["end_s"]
    return real


@st.composite
def protocol_scenarios(draw):
    s = draw(scenarios())
    protocol = {
        "ack_timeout_mode": draw(st.sampled_from(list(TimeoutMode))),  # members: model_copy does not validate
        "backoff_factor": draw(st.sampled_from([1.0, 1.5, 2.0])),
    }
    return s.model_copy(
        update={
            "protocol": s.protocol.model_copy(update=protocol),
            "cloud": s.cloud.model_copy(update={"ack_delay_ms": draw(st.sampled_from([0.0, 5.0]))}),
        }
    )


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(protocol_scenarios())
def test_real_uploader_matches_the_naive_reference(s):
    assert_same(s)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(protocol_scenarios(), st.sampled_from([0.002, 0.05, 0.3]))
def test_with_a_slow_cloud_the_real_uploader_matches_the_reference(s, service_s):
    """The system-mode path (net.receiver.CloudIngest): copies decoded one at a time, ACKed after."""
    assert_same(s, service_s)


def test_a_copy_for_a_slow_cloud_is_handled_at_its_arrival_even_if_the_uploader_turns_quiet():
    """Regression (found by the comparison above): a copy that must reach a slow cloud at its own time
    (`DeferredArrivals.add_copy(own_time=True)`) shared one wake-up, which was not renewed once the
    producer's promise made the uploader quiet; the copy then waited for the next timer or call, so
    the cloud started decoding keyframe 6 of agent 1 at 2.6456 s instead of its arrival at 2.5263 s."""
    s = scenario(
        seed=276,
        duration_s=3.0,
        drain_s=0.0,
        agents=2,
        synthetic={"arrival": "poisson", "rate_hz": 4.0, "mean_size_mb": 0.578125},
        link={"uplink": {"bandwidth_mbps": 21.0, "queue": {"bytes": 2_000_000}}, "downlink": {"delay_ms": 0.0}},
        protocol={
            "ack_timeout_ms": 480.0,
            "backoff_factor": 1.5,
            "max_timeout_ms": 1920.0,
            "budget_mb": 2.5,
            "policy": "block",
        },
        output={"timeseries_interval_s": 2.0},
    )
    real = assert_same(s, service_s=0.3)
    keyframe_6 = real["agents"][1]["records"][6]
    assert keyframe_6[3] == [1.4441325590689271, 1.924132559068927, 2.644132559068927]  # resent at its deadline
    assert keyframe_6[8] == 2.526275416211784 + 0.3  # inserted one decode after its copy arrived


@pytest.mark.parametrize("policy", ["block", "drop_oldest", "drop_newest"])
def test_a_busy_lossy_fleet_matches_the_reference(policy):
    """Beyond the random small cases: 3 agents on one lossy, jittery, rate-limited cell with an
    outage, a full window and a full Q_t, so every path of the protocol is taken many times."""
    s = scenario(
        seed=11,
        agents=3,
        duration_s=30,
        drain_s=15,
        synthetic={"rate_hz": 3.0, "mean_size_mb": 0.4, "std_size_mb": 0.1, "size_distribution": "lognormal"},
        link={
            "uplink": {
                "bandwidth_mbps": 40,
                "delay_ms": 30,
                "jitter_ms": 20,
                "loss": {"model": "gilbert_elliott", "p": 0.1, "r": 0.4},
                "outages": {"windows_s": [[8, 11]]},
                "corrupt_rate": 0.05,
            },
            "downlink": {"delay_ms": 30, "jitter_ms": 40, "loss": {"model": "bernoulli", "rate": 0.15}},
            "agents_per_cell": 3,
        },
        protocol={"window": 3, "ack_timeout_ms": 300, "budget_mb": 2.5, "policy": policy, "max_retries": 4},
    )
    real = assert_same(s)
    records = [r for agent in real["agents"].values() for r in agent["records"]]
    assert len(records) > 200
    fates = {fate for r in records for fate in r[4]}
    assert {Fate.DELIVERED, Fate.LOST, Fate.CORRUPTED} <= fates
    reasons = {r[7] for r in records}
    assert "retries_exhausted" in reasons
