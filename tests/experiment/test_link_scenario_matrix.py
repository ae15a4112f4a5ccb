"""Every shipped link-only scenario (scenarios/link/*.yaml, and every point of every link-only sweep
in scenarios/sweeps/) runs for a few simulated seconds and keeps the run's invariants: every keyframe
accounted for, the bottleneck never serves more than its capacity, the counters of the edge, the cloud
and the links agree with the records.

Shortened, not changed otherwise: `duration_s` and `drain_s` are capped, and a fixed outage window is
moved to start at 1 s (keeping up to 3 s of it), so the outage sweeps still run an outage.
"""

from pathlib import Path

import pytest

from simulator.experiment.metrics import run_metrics
from simulator.experiment.runner import simulate
from simulator.experiment.scenario import Scenario, load_scenario
from simulator.experiment.sweep import load_sweep, scenario_of
from simulator.net.config import Transport
from simulator.net.records import DropReason
from simulator.system.config import SourceKind

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
DURATION_S, DRAIN_S, MAX_AGENTS = 4.0, 4.0, 30
# drops decided when the keyframe is offered (it never entered Q_t); the others leave Q_t
REFUSED_AT_OFFER = {
    DropReason.POLICY_DROP_NEWEST,
    DropReason.POLICY_ALL_IN_FLIGHT,
    DropReason.TOO_LARGE,
    DropReason.BLOCKED_AT_EDGE,
}


def _shortened(s: Scenario) -> Scenario:
    link = s.link.model_dump()
    for direction in ("uplink", "downlink"):
        windows = link[direction]["outages"]["windows_s"]
        if windows:
            start, end = windows[0]
            link[direction]["outages"]["windows_s"] = [[1.0, 1.0 + min(end - start, 3.0)]]
    if link["agents_per_cell"] is not None:
        link["agents_per_cell"] = min(link["agents_per_cell"], MAX_AGENTS)
    return s.model_validate(
        s.model_dump()
        | {
            "duration_s": min(s.duration_s, DURATION_S),
            "drain_s": min(s.drain_s, DRAIN_S),
            "agents": min(s.agents, MAX_AGENTS),
            "link": link,
        }
    )


def _link_only_scenarios() -> list[tuple[str, Scenario]]:
    found = [(f"link/{p.name}", load_scenario(p)) for p in sorted((SCENARIOS / "link").glob("*.yaml"))]
    for path in sorted((SCENARIOS / "sweeps").glob("*.yaml")):
        sweep = load_sweep(path, allow_large=True)
        for i, point in enumerate(sweep.points):
            s = scenario_of(point)
            if s.source is SourceKind.SYNTHETIC:
                found.append((f"sweeps/{path.stem}[{i}]", s))
    return found


MATRIX = _link_only_scenarios()


def test_the_matrix_finds_the_shipped_link_scenarios():
    names = [name for name, _ in MATRIX]
    assert {"link/baseline_2agents.yaml", "link/fleet_100agents.yaml"} <= set(names)
    assert sum(name.startswith("sweeps/link_") for name in names) >= 60  # 11 link sweeps today
    assert not any(name.startswith(("sweeps/bandwidth", "sweeps/stress")) for name in names)  # SLAM sweeps


@pytest.mark.parametrize("name,scenario", MATRIX, ids=[name for name, _ in MATRIX])
def test_shipped_link_scenario_keeps_the_run_invariants(name, scenario):
    s = _shortened(scenario)
    base_dir = SCENARIOS / name.split("/")[0]
    out = simulate(s, base_dir=base_dir)
    tcp = s.link.transport is Transport.TCP
    budget = int(s.protocol.budget_mb * 1e6)
    assert s.duration_s <= out.end_s <= s.duration_s + s.drain_s + 1e-9
    assert len(out.agents) == s.agents
    attempts_on: dict[str, int] = {}
    for a, agent in out.agents.items():
        records, up, inbox = agent.records, agent.uploader, agent.inbox
        statuses = [r.status for r in records]
        # every keyframe accounted for, by the records and by the counters
        refused_at_offer = sum(r.drop_reason in REFUSED_AT_OFFER for r in records)
        assert up.generated == len(records) == up.accepted + refused_at_offer
        assert up.acked == statuses.count("acked")
        assert up.dropped == statuses.count("dropped")
        assert statuses.count("queued") == agent.queue_trace[-1][1]
        assert [r.seq for r in records] == sorted({r.seq for r in records})
        # each record's own story is consistent
        for r in records:
            assert r.attempt_times == sorted(r.attempt_times)
            assert len(r.attempt_fates) == len(r.attempt_times)
            assert all(t >= r.created_s for t in r.attempt_times)
            if r.acked_s is not None:
                assert r.inserted_s is not None and r.attempt_times[0] < r.inserted_s <= r.acked_s <= out.end_s
            if r.inserted_s is not None:
                assert r.attempt_times and r.inserted_s > r.attempt_times[0]
            if r.dropped_s is not None:
                assert r.drop_reason is not None and r.dropped_s >= r.created_s
        # the edge's counters agree with the records
        assert up.attempts == sum(len(r.attempt_times) for r in records)
        assert up.retransmissions == up.attempts - sum(bool(r.attempt_times) for r in records)
        assert up.acks_received == up.acked + up.duplicate_acks + up.late_acks
        # the cloud inserts each keyframe once and ACKs at most what it received
        assert inbox.inserted == sum(r.inserted_s is not None for r in records) <= up.generated
        assert agent.duplicates_inserted == 0
        assert inbox.acks_sent == inbox.inserted + inbox.duplicates
        assert inbox.received == inbox.inserted + inbox.duplicates + inbox.malformed
        assert up.acks_received + up.malformed_acks <= inbox.acks_sent
        assert inbox.received <= up.attempts
        # Q_t stays within its budget
        for _, q, queue_bytes, _ in agent.queue_trace:
            assert 0 <= queue_bytes <= budget and q >= 0
            if s.protocol.max_queue_keyframes is not None:
                assert q <= s.protocol.max_queue_keyframes
        cell = s.link.agents_per_cell
        uplink = f"uplink/{a}" if cell is None else f"uplink/cell{a // cell}"
        attempts_on[uplink] = attempts_on.get(uplink, 0) + up.attempts
        if not tcp:  # one message per ACK on the agent's own downlink
            assert out.downlinks[f"downlink/{a}"].stats.messages_sent == inbox.acks_sent
    for name_, link in out.uplinks.items():
        stats = link.stats
        assert stats.messages_sent == stats.delivered + stats.lost + stats.queue_full + stats.corrupted
        if not tcp:  # one message per attempt (TCP sends segments)
            assert stats.messages_sent == attempts_on[name_]
        if link.capacity_bytes is not None:
            assert 0 <= link.bytes_served <= link.capacity_bytes * (1 + 1e-12)
    # the sampled link state: served bytes never decrease, never exceed what could be served
    trace = out.link_trace
    last: dict[str, float] = {}
    for link_name, backlog, served in zip(trace.link, trace.backlog_bytes, trace.served_bytes, strict=True):
        assert backlog >= 0 and last.get(link_name, 0.0) - 1e-6 <= served <= out.uplinks[link_name].bytes_served + 1e-6
        last[link_name] = served
    metrics = run_metrics(out)
    assert metrics["keyframes_generated"] == (
        metrics["keyframes_acked"] + metrics["keyframes_dropped"] + metrics["keyframes_queued_at_end"]
    )
    assert metrics["duplicates_inserted"] == 0
    assert metrics["attempts"] > 0  # the shortened run still sends keyframes
    for link_metrics in metrics["links"].values():
        if link_metrics.get("utilisation") is not None:
            assert 0 <= link_metrics["utilisation"] <= 1.0 + 1e-12
