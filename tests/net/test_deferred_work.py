"""Deferred work changes the event count, never the outcome.

Every scenario is run twice: as is (an instant cloud's reaction to a copy computed when it is sent,
if the uplink keeps order; copies and ACKs nobody waits on processed at the producer's next call,
EdgeUploader.expect_call_at) and event by event (every copy reaches the cloud at its own event, the
producer's promises ignored). Records, Q_t traces and every counter must be identical, float for float.
"""

import dataclasses

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import simulator.net.deferred as deferred
import simulator.net.uploader as uploader
from simulator.net.config import TimeoutMode
from simulator.net.link import Link
from simulator.net.uploader import EdgeUploader
from simulator.net.wakeup import Wakeup
from tests.net.helpers import scenario, simulate
from tests.net.test_invariants import scenarios

RECORD_FIELDS = (
    "agent",
    "seq",
    "size_bytes",
    "created_s",
    "attempt_times",
    "attempt_fates",
    "acked_s",
    "dropped_s",
    "drop_reason",
    "inserted_s",
)


class CountedWakeup(Wakeup):
    made = 0

    def __init__(self, *args):
        CountedWakeup.made += 1
        super().__init__(*args)


def protocol_events(s, monkeypatch, defer):
    """How many events the protocol scheduled (arrivals, ACKs, timers)."""
    CountedWakeup.made = 0
    for module in (uploader, deferred):
        monkeypatch.setattr(module, "Wakeup", CountedWakeup)
    outcome(s, monkeypatch, defer)
    for module in (uploader, deferred):
        monkeypatch.setattr(module, "Wakeup", Wakeup)
    return CountedWakeup.made


def outcome(s, monkeypatch=None, defer=True):
    if not defer:
        offer, expect_call_at = EdgeUploader.offer, EdgeUploader.expect_call_at
        in_order = Link.__dict__["delivers_in_order"]
        monkeypatch.setattr(EdgeUploader, "offer", lambda self, *args: offer(self, *args[:4]))  # no promise
        monkeypatch.setattr(EdgeUploader, "expect_call_at", lambda self, t_s: expect_call_at(self, None))
        monkeypatch.setattr(Link, "delivers_in_order", property(lambda self: False))
    out = simulate(s)
    if not defer:
        monkeypatch.setattr(EdgeUploader, "offer", offer)
        monkeypatch.setattr(EdgeUploader, "expect_call_at", expect_call_at)
        monkeypatch.setattr(Link, "delivers_in_order", in_order)
    return {
        "end_s": out.end_s,
        "records": [tuple(getattr(r, f) for f in RECORD_FIELDS) for r in out.records()],
        "traces": {a: list(agent.queue_trace) for a, agent in out.agents.items()},
        "uploader_stats": {a: dataclasses.asdict(agent.uploader) for a, agent in out.agents.items()},
        "inbox_stats": {a: dataclasses.asdict(agent.inbox) for a, agent in out.agents.items()},
        "links": {name: dataclasses.asdict(link) for name, link in (out.uplinks | out.downlinks).items()},
        "link_trace": dataclasses.asdict(out.link_trace),
    }


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(scenarios(), st.sampled_from(list(TimeoutMode)))  # members, not strings: model_copy does not validate
def test_deferred_work_gives_the_same_outcome_as_one_event_each(monkeypatch, s, timeout_mode):
    s = s.model_copy(update={"protocol": s.protocol.model_copy(update={"ack_timeout_mode": timeout_mode})})
    assert outcome(s) == outcome(s, monkeypatch, defer=False)


@pytest.mark.parametrize("policy", ["block", "drop_oldest"])
def test_fleet_with_losses_and_a_full_window_matches_event_by_event(monkeypatch, policy):
    """A busier case than the random ones: 5 agents on a shared, lossy, jittery cell that fills the
    window and the budget, so deferral is switched on and off many times."""
    s = scenario(
        seed=7,
        agents=5,
        duration_s=60,
        drain_s=30,
        synthetic={"rate_hz": 2.0, "mean_size_mb": 0.5},
        link={
            "uplink": {
                "bandwidth_mbps": 60,
                "delay_ms": 40,
                "jitter_ms": 30,
                "loss": {"model": "bernoulli", "rate": 0.1},
            },
            "downlink": {"delay_ms": 40, "jitter_ms": 30, "loss": {"model": "bernoulli", "rate": 0.1}},
            "agents_per_cell": 5,
        },
        protocol={"window": 2, "ack_timeout_ms": 400, "budget_mb": 3, "policy": policy},
    )
    deferred = outcome(s)
    assert deferred == outcome(s, monkeypatch, defer=False)
    assert len(deferred["records"]) > 500
    # and the deferral did happen: far fewer protocol events for the same outcome
    assert protocol_events(s, monkeypatch, defer=True) < 0.8 * protocol_events(s, monkeypatch, defer=False)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_ties_between_agents_on_a_shared_cell_match_event_by_event(monkeypatch, seed):
    """Phase-aligned agents without jitter offer, time out and get ACKs at exactly the same float
    times. Such ties run in agent order (deferred.agent_rank), not in the order their events were
    created, which deferred work changes: without that rule every seed here differs."""
    s = scenario(
        seed=seed,
        agents=4,
        duration_s=30,
        drain_s=10,
        synthetic={"rate_hz": 2.0, "mean_size_mb": 0.2, "random_phase": False},
        link={
            "uplink": {"bandwidth_mbps": 20, "delay_ms": 20, "loss": {"model": "bernoulli", "rate": 0.3}},
            "downlink": {"delay_ms": 20, "loss": {"model": "bernoulli", "rate": 0.3}},
            "agents_per_cell": 4,
        },
        protocol={"ack_timeout_ms": 200, "window": 2},
    )
    assert outcome(s) == outcome(s, monkeypatch, defer=False)
