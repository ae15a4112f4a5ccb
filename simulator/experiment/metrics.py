"""Summary metrics of a run, overall and per agent, from the records and traces it left."""

from collections import Counter
from typing import Any

import numpy as np

from simulator.net.link import Link
from simulator.net.protocol import EdgeUploader, KeyframeRecord
from simulator.system.link_only import SimOutcome


def time_weighted_percentile(times_s: np.ndarray, values: np.ndarray, end_s: float, q: float) -> float:
    """Percentile of a step function (value[i] holds from times[i] to times[i+1]) over [t0, end]."""
    if values.size == 0:
        return 0.0
    durations = np.diff(np.append(times_s, max(end_s, float(times_s[-1]))))
    if durations.sum() <= 0:
        return float(values[-1])
    order = np.argsort(values, kind="stable")
    cum = np.cumsum(durations[order]) / durations.sum()
    index = int(np.searchsorted(cum, q / 100.0, side="left"))
    return float(values[order][min(index, values.size - 1)])


def _latency_summary(latencies: list[float]) -> dict[str, float | None]:
    if not latencies:
        return {"mean": None, "p50": None, "p90": None, "p99": None, "max": None}
    arr = np.asarray(latencies)
    return {
        "mean": float(arr.mean()),
        "p50": float(np.percentile(arr, 50)),
        "p90": float(np.percentile(arr, 90)),
        "p99": float(np.percentile(arr, 99)),
        "max": float(arr.max()),
    }


def agent_metrics(
    uploader: EdgeUploader, inserted: int, duplicates: int, malformed: int, end_s: float
) -> dict[str, Any]:
    records: list[KeyframeRecord] = uploader.records
    trace = np.asarray(uploader.trace, dtype=np.float64).reshape(-1, 4)
    times, q, queue_bytes, fixed = trace[:, 0], trace[:, 1], trace[:, 2], trace[:, 3]
    stats = uploader.stats
    statuses = Counter(r.status for r in records)
    generated = len(records)
    return {
        "keyframes_generated": generated,
        "keyframes_acked": statuses["acked"],
        "keyframes_dropped": statuses["dropped"],
        "keyframes_queued_at_end": statuses["queued"],
        "keyframes_inserted": inserted,
        "duplicates_received": duplicates,
        "duplicates_inserted": sum(1 for r in records if r.inserted_s is not None) - inserted,
        "malformed_rejected": malformed,
        "cloud_input_kf_ratio": inserted / generated if generated else 1.0,
        "q_max": int(q.max()) if q.size else 0,
        "q_p99": time_weighted_percentile(times, q, end_s, 99.0),
        "m_edge_max_bytes": int((queue_bytes + fixed).max()) if q.size else 0,
        "queue_max_bytes": int(queue_bytes.max()) if q.size else 0,
        "upload_latency_s": _latency_summary([r.acked_s - r.created_s for r in records if r.acked_s is not None]),
        "insert_latency_s": _latency_summary([r.inserted_s - r.created_s for r in records if r.inserted_s is not None]),
        "attempts": stats.attempts,
        "retransmissions": stats.retransmissions,
        "timeouts": stats.timeouts,
        "blocked_offers": stats.blocked_offers,
        "duplicate_acks": stats.duplicate_acks,
        "malformed_acks": stats.malformed_acks,
        "drop_reasons": dict(sorted(Counter(r.drop_reason for r in records if r.drop_reason).items())),
    }


def link_metrics(link: Link, end_s: float) -> dict[str, Any]:
    s = link.stats
    capacity = link.capacity_bytes(0.0, end_s)
    return {
        "messages_sent": s.messages_sent,
        "delivered": s.delivered,
        "lost": s.lost,
        "queue_full": s.queue_full,
        "corrupted": s.corrupted,
        "bytes_offered": s.bytes_offered,
        "bytes_served": s.bytes_served,
        "utilisation": (s.bytes_served / capacity) if np.isfinite(capacity) and capacity > 0 else None,
    }


_SUMMED = (
    "keyframes_generated",
    "keyframes_acked",
    "keyframes_dropped",
    "keyframes_queued_at_end",
    "keyframes_inserted",
    "duplicates_received",
    "duplicates_inserted",
    "malformed_rejected",
    "attempts",
    "retransmissions",
    "timeouts",
    "blocked_offers",
    "duplicate_acks",
    "malformed_acks",
)
_MAXED = ("q_max", "q_p99", "m_edge_max_bytes", "queue_max_bytes")


def run_metrics(outcome: SimOutcome) -> dict[str, Any]:
    fabric = outcome.fabric
    receiver = fabric.receiver
    agents: dict[str, dict[str, Any]] = {}
    for agent, uploader in fabric.uploaders.items():
        r = receiver.per_agent[agent]
        agents[str(agent)] = agent_metrics(uploader, r.inserted, r.duplicates, r.malformed, outcome.end_s)
        if outcome.agent_metrics and agent in outcome.agent_metrics:
            agents[str(agent)].update(outcome.agent_metrics[agent])
    overall: dict[str, Any] = {key: sum(a[key] for a in agents.values()) for key in _SUMMED}
    overall.update({key: max(a[key] for a in agents.values()) for key in _MAXED})
    generated = overall["keyframes_generated"]
    overall["cloud_input_kf_ratio"] = overall["keyframes_inserted"] / generated if generated else 1.0
    records = fabric.records()
    overall["upload_latency_s"] = _latency_summary([r.acked_s - r.created_s for r in records if r.acked_s is not None])
    reasons: Counter[str] = Counter()
    for a in agents.values():
        reasons.update(a["drop_reasons"])
    overall["drop_reasons"] = dict(sorted(reasons.items()))
    overall["sim_end_s"] = outcome.end_s
    overall["sources_stop_s"] = outcome.sources_stop_s
    overall["links"] = {name: link_metrics(link, outcome.end_s) for name, link in fabric.uplinks.items()}
    downlinks = [link_metrics(link, outcome.end_s) for link in fabric.downlinks.values()]
    overall["links"]["downlinks_total"] = {
        key: sum(d[key] for d in downlinks)
        for key in ("messages_sent", "delivered", "lost", "queue_full", "corrupted", "bytes_offered")
    }
    if outcome.extra_metrics:
        overall.update(outcome.extra_metrics)
    overall["agents"] = agents
    return overall
