"""Deferred work (EdgeUploader.expect_call_at) changes the event count, never the outcome.

Every scenario is run twice: as is (copies reaching the cloud and ACKs nobody waits on are
processed at the producer's next call) and with the producer's promises ignored (one event each).
Records, Q_t traces and every counter must be identical, float for float.
"""

import dataclasses

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import simulator.net.protocol as protocol
from simulator.net.protocol import EdgeUploader
from tests.net.helpers import scenario, simulate
from tests.net.test_invariants import scenarios

RECORD_FIELDS = ("agent", "seq", "size_bytes", "created_s", "attempt_times", "attempt_fates", "acked_s",
                 "dropped_s", "drop_reason", "inserted_s")


class CountedWakeup(protocol.Wakeup):
    made = 0

    def __init__(self, *args):
        CountedWakeup.made += 1
        super().__init__(*args)


def protocol_events(s, monkeypatch, defer):
    """How many events the protocol scheduled (arrivals, ACKs, timers)."""
    CountedWakeup.made = 0
    monkeypatch.setattr(protocol, "Wakeup", CountedWakeup)
    outcome(s, monkeypatch, defer)
    monkeypatch.setattr(protocol, "Wakeup", CountedWakeup.__mro__[1])
    return CountedWakeup.made


def outcome(s, monkeypatch=None, defer=True):
    if not defer:
        original = EdgeUploader.expect_call_at
        monkeypatch.setattr(EdgeUploader, "expect_call_at", lambda self, t_s: original(self, None))
    out = simulate(s)
    if not defer:
        monkeypatch.setattr(EdgeUploader, "expect_call_at", original)
    fabric = out.fabric
    return {
        "end_s": out.end_s,
        "records": [tuple(getattr(r, f) for f in RECORD_FIELDS) for r in fabric.records()],
        "traces": {a: list(u.trace) for a, u in fabric.uploaders.items()},
        "uploader_stats": {a: dataclasses.asdict(u.stats) for a, u in fabric.uploaders.items()},
        "receiver_stats": {a: dataclasses.asdict(st) for a, st in fabric.receiver.per_agent.items()},
        "links": {name: dataclasses.asdict(link.stats) for name, link in fabric.uplinks.items()}
        | {f"down{a}": dataclasses.asdict(link.stats) for a, link in fabric.downlinks.items()},
        "link_trace": dataclasses.asdict(fabric.link_trace),
    }


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(scenarios(), st.sampled_from(["fixed", "adaptive"]))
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
            "uplink": {"bandwidth_mbps": 60, "delay_ms": 40, "jitter_ms": 30, "loss": {"model": "bernoulli", "rate": 0.1}},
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
