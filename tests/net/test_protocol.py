"""The upload-ACK-release protocol, traced event by event (SimPy's own test style)."""

import pytest
import simpy

from simulator.net.config import LinkConfig, ProtocolConfig
from simulator.net.link import Fate, Link
from simulator.net.receiver import AgentInbox
from simulator.net.records import DropReason, Offer
from simulator.net.uploader import uploader_class


class ScriptedLink(Link):
    """A link whose fates follow a script (then deliver), with a fixed one-way delay."""

    def __init__(self, fates, delay_s):
        super().__init__(LinkConfig(), 0, "scripted", 100)
        self.script = list(fates)
        self.delay_s = delay_s

    def transmit(self, now, size_bytes):
        fate = self.script.pop(0) if self.script else Fate.DELIVERED
        return fate, now + self.delay_s


def build(up_fates=(), down_fates=(), up_delay_s=0.2, down_delay_s=0.1, **protocol):
    env = simpy.Environment()
    config = ProtocolConfig(**{"ack_timeout_ms": 1000, "backoff_factor": 2.0, "max_timeout_ms": 8000, **protocol})
    inbox = AgentInbox(env, 0, ScriptedLink(down_fates, down_delay_s), config.ack_size_bytes)
    uploader = uploader_class(config.policy)(env, 0, config, ScriptedLink(up_fates, up_delay_s), inbox)
    return env, uploader, inbox


def test_lost_keyframe_is_retransmitted_after_t_ack_then_acked():
    env, up, rx = build(up_fates=[Fate.LOST])
    up.offer(0, 1000, 0.0)
    env.run(until=10)
    record = up.records[0]
    assert record.attempt_times == [0.0, 1.0]
    assert record.attempt_fates == [Fate.LOST, Fate.DELIVERED]
    assert record.inserted_s == 1.2 and record.acked_s == 1.3
    assert up.q_len == 0 and up.stats.retransmissions == 1


def test_lost_ack_gives_a_duplicate_that_is_re_acked_not_re_inserted():
    env, up, rx = build(down_fates=[Fate.LOST])
    up.offer(0, 1000, 0.0)
    env.run(until=10)
    record = up.records[0]
    assert record.attempt_times == [0.0, 1.0]
    assert record.inserted_s == 0.2  # the first copy
    assert record.acked_s == 1.3  # ACK of the duplicate
    assert rx.stats.inserted == 1 and rx.stats.duplicates == 1 and rx.stats.acks_sent == 2


def test_backoff_doubles_the_timeout_up_to_the_cap():
    env, up, _ = build(up_fates=[Fate.LOST] * 6, max_timeout_ms=4000)
    up.offer(0, 1000, 0.0)
    env.run(until=60)
    assert up.records[0].attempt_times == [0.0, 1.0, 3.0, 7.0, 11.0, 15.0, 19.0]


def test_retry_cap_drops_with_a_reason():
    env, up, _ = build(up_fates=[Fate.LOST] * 10, max_retries=2)
    up.offer(0, 1000, 0.0)
    env.run(until=60)
    record = up.records[0]
    assert len(record.attempt_times) == 3
    assert record.status == "dropped" and record.drop_reason == DropReason.RETRIES_EXHAUSTED
    assert up.q_len == 0


def test_window_limits_keyframes_in_flight():
    env, up, _ = build(window=2)
    for seq in range(5):
        up.offer(seq, 1000, 0.0)
    assert up.in_flight == 2
    env.run(until=10)
    sends = [r.attempt_times[0] for r in up.records]
    assert sends == pytest.approx([0.0, 0.0, 0.3, 0.3, 0.6])


def test_corrupted_keyframe_is_rejected_counted_and_resent():
    env, up, rx = build(up_fates=[Fate.CORRUPTED])
    up.offer(0, 1000, 0.0)
    env.run(until=10)
    assert rx.stats.malformed == 1 and rx.stats.inserted == 1
    assert up.records[0].acked_s == 1.3


def test_budget_policies():
    env, up, _ = build(budget_mb=0.003, policy="drop_newest", window=1)
    assert [up.offer(s, 1000, 0.0) for s in range(4)] == [Offer.ACCEPTED] * 3 + [Offer.DROPPED]
    assert up.records[3].drop_reason == DropReason.POLICY_DROP_NEWEST

    env, up, _ = build(budget_mb=0.003, policy="drop_oldest", window=1)
    for s in range(5):
        up.offer(s, 1000, 0.0)
    assert list(up.queue) == [0, 3, 4]  # seq 0 is in flight (test_drop_oldest_never_drops_a_keyframe_in_flight)
    assert [r.drop_reason for r in up.records[1:3]] == [DropReason.POLICY_DROP_OLDEST] * 2

    env, up, _ = build(budget_mb=0.003, policy="block", window=1)
    assert [up.offer(s, 1000, 0.0) for s in range(4)] == [Offer.ACCEPTED] * 3 + [Offer.BLOCKED]
    assert len(up.records) == 3 and up.stats.blocked_offers == 1

    env, up, _ = build(budget_mb=0.003, max_queue_keyframes=2, policy="drop_newest")
    assert [up.offer(s, 1000, 0.0) for s in range(3)] == [Offer.ACCEPTED] * 2 + [Offer.DROPPED]


def test_keyframe_larger_than_the_whole_budget_is_dropped_with_a_reason():
    env, up, _ = build(budget_mb=0.001, policy="block")
    assert up.offer(0, 5000, 0.0) is Offer.DROPPED
    assert up.records[0].drop_reason == DropReason.TOO_LARGE


def test_queue_trace_records_every_change():
    env, up, _ = build()
    up.offer(0, 1000, 0.0)
    env.run(until=1)
    assert up.trace == [(0.0, 0, 0, 0), (0.0, 1, 1000, 0), (pytest.approx(0.3), 0, 0, 0)]


def test_adaptive_timeout_follows_the_round_trip_and_avoids_spurious_retransmissions():
    from tests.net.helpers import scenario, simulate

    raw = dict(
        agents=2, synthetic={"rate_hz": 1.9, "mean_size_mb": 0.5}, duration_s=60,
        link={"uplink": {"bandwidth_mbps": 10, "queue": {"bytes": 10**9}}, "agents_per_cell": 2},
        protocol={"window": 4, "ack_timeout_ms": 500, "max_timeout_ms": 30000},
    )
    fixed = simulate(scenario(**raw))
    raw["protocol"] = {**raw["protocol"], "ack_timeout_mode": "adaptive"}
    adaptive = simulate(scenario(**raw))
    fixed_rtx = sum(a.uploader.retransmissions for a in fixed.agents.values())
    adaptive_rtx = sum(a.uploader.retransmissions for a in adaptive.agents.values())
    assert fixed_rtx > 50 and adaptive_rtx < fixed_rtx / 5
    assert all(a.rto_s > 0.5 for a in adaptive.agents.values())


def test_drop_oldest_never_drops_a_keyframe_in_flight():
    """Seq 0 is on the wire (window 1): the oldest keyframe not in flight (seq 1) makes room instead,
    and seq 0 is inserted once and acknowledged, its ACK neither duplicate nor late."""
    env, up, inbox = build(budget_mb=0.003, policy="drop_oldest", window=1)
    assert [up.offer(s, 1000, 0.0) for s in range(4)] == [Offer.ACCEPTED] * 4
    assert list(up.queue) == [0, 2, 3]
    assert [r.drop_reason for r in up.records] == [None, DropReason.POLICY_DROP_OLDEST, None, None]
    env.run(until=10)
    assert [r.status for r in up.records] == ["acked", "dropped", "acked", "acked"]
    assert up.records[1].inserted_s is None and up.records[1].attempt_times == []
    assert inbox.stats.inserted == 3 and inbox.stats.duplicates == 0
    assert up.stats.duplicate_acks == 0 and up.stats.late_acks == 0


def test_drop_oldest_drops_the_new_keyframe_when_every_held_one_is_in_flight():
    env, up, inbox = build(budget_mb=0.003, policy="drop_oldest", window=3)
    assert [up.offer(s, 1000, 0.0) for s in range(4)] == [Offer.ACCEPTED] * 3 + [Offer.DROPPED]
    assert up.records[3].drop_reason == DropReason.POLICY_ALL_IN_FLIGHT
    env.run(until=10)
    assert [r.status for r in up.records] == ["acked", "acked", "acked", "dropped"]
    assert up.stats.duplicate_acks == 0 and up.stats.late_acks == 0 and inbox.stats.inserted == 3


def test_an_ack_for_a_keyframe_already_acked_is_a_duplicate_ack():
    """The first ACK comes after the deadline (0.2 + 0.9 > 1.0): the resend is re-ACKed by the cloud,
    and that second ACK finds the keyframe released."""
    env, up, inbox = build(down_delay_s=0.9)
    up.offer(0, 1000, 0.0)
    env.run(until=10)
    assert up.records[0].attempt_times == [0.0, 1.0] and up.records[0].acked_s == pytest.approx(1.1)
    assert inbox.stats.inserted == 1 and inbox.stats.duplicates == 1
    assert up.stats.duplicate_acks == 1 and up.stats.late_acks == 0


def test_an_ack_for_a_keyframe_the_edge_gave_up_is_a_late_ack():
    """Copies take 3.5 s; after 2 attempts (deadlines 1 s, then 2 s) the edge drops the keyframe at
    3 s. The cloud still inserts the first copy at 3.5 s: dropped at the edge, inserted at the cloud,
    and both ACKs are late, not duplicate."""
    env, up, inbox = build(up_delay_s=3.5, max_retries=1)
    up.offer(0, 1000, 0.0)
    env.run(until=20)
    record = up.records[0]
    assert record.status == "dropped" and record.drop_reason == DropReason.RETRIES_EXHAUSTED
    assert record.dropped_s == 3.0 and record.inserted_s == 3.5
    assert inbox.stats.inserted == 1 and inbox.stats.duplicates == 1
    assert up.stats.late_acks == 2 and up.stats.duplicate_acks == 0


class ForgetfulSet(set):
    """A broken once-only rule: the cloud never recognises a seq it inserted."""

    def __contains__(self, item):
        return False


def test_a_seq_stored_twice_shows_in_the_clouds_own_count():
    """duplicates_inserted is counted against the cloud's database, not set once per record: break the
    once-only rule and the resend of a keyframe whose ACK was lost is stored a second time."""
    env, up, inbox = build(down_fates=[Fate.LOST])
    up.offer(0, 1000, 0.0)
    env.run(until=10)
    assert inbox.stored_seqs == [0] and inbox.duplicates_stored() == 0

    env, up, inbox = build(down_fates=[Fate.LOST])
    inbox.inserted = ForgetfulSet()
    up.offer(0, 1000, 0.0)
    env.run(until=10)
    assert inbox.stored_seqs == [0, 0] and inbox.duplicates_stored() == 1


def test_duplicates_inserted_metric_can_fail(monkeypatch):
    import simulator.system.fabric as fabric
    from simulator.experiment.metrics import run_metrics
    from tests.net.helpers import scenario, simulate

    class ForgetfulInbox(AgentInbox):
        def __init__(self, *args):
            super().__init__(*args)
            self.inserted = ForgetfulSet()

    lossy_acks = scenario(link={"downlink": {"delay_ms": 5, "loss": {"model": "bernoulli", "rate": 0.3}}})
    honest = run_metrics(simulate(lossy_acks))
    assert honest["duplicates_received"] > 5 and honest["duplicates_inserted"] == 0
    monkeypatch.setattr(fabric, "AgentInbox", ForgetfulInbox)
    broken = run_metrics(simulate(lossy_acks))
    assert broken["duplicates_inserted"] == honest["duplicates_received"] > 5
