"""Summary metrics of a run, overall and per agent, from the records and traces it left."""

from collections import Counter
from typing import Any

import numpy as np

from simulator.experiment.columns import RecordColumns, RunColumns, TraceColumns, run_columns
from simulator.net.link import Link
from simulator.net.protocol import EdgeUploader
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


def _latency_summary(latencies: np.ndarray) -> dict[str, float | None]:
    if not latencies.size:
        return {"mean": None, "p50": None, "p90": None, "p99": None, "max": None}
    return {
        "mean": float(latencies.mean()),
        "p50": float(np.percentile(latencies, 50)),
        "p90": float(np.percentile(latencies, 90)),
        "p99": float(np.percentile(latencies, 99)),
        "max": float(latencies.max()),
    }


def _since_created(times_s: np.ndarray, columns: RecordColumns) -> np.ndarray:
    """`times_s - created_s` of the records where `times_s` is set (not NaN), in record order."""
    done = ~np.isnan(times_s)
    return times_s[done] - columns.created_s[done]


def agent_metrics(
    uploader: EdgeUploader,
    columns: RecordColumns,
    trace: TraceColumns,
    inserted: int,
    duplicates: int,
    malformed: int,
    end_s: float,
) -> dict[str, Any]:
    """`columns` and `trace`: the uploader's records and Q_t trace as columns (RunColumns)."""
    times, q, queue_bytes, fixed = trace
    stats = uploader.stats
    generated = len(columns)
    status = columns.status
    return {
        "keyframes_generated": generated,
        "keyframes_acked": int(np.count_nonzero(status == "acked")),
        "keyframes_dropped": int(np.count_nonzero(status == "dropped")),
        "keyframes_queued_at_end": int(np.count_nonzero(status == "queued")),
        "keyframes_inserted": inserted,
        "duplicates_received": duplicates,
        "duplicates_inserted": int(np.count_nonzero(~np.isnan(columns.inserted_s))) - inserted,
        "malformed_rejected": malformed,
        "cloud_input_kf_ratio": inserted / generated if generated else 1.0,
        "q_max": int(q.max()) if q.size else 0,
        "q_p99": time_weighted_percentile(times, q.astype(np.float64), end_s, 99.0),
        "m_edge_max_bytes": int((queue_bytes + fixed).max()) if q.size else 0,
        "queue_max_bytes": int(queue_bytes.max()) if q.size else 0,
        "upload_latency_s": _latency_summary(_since_created(columns.acked_s, columns)),
        "insert_latency_s": _latency_summary(_since_created(columns.inserted_s, columns)),
        "attempts": stats.attempts,
        "retransmissions": stats.retransmissions,
        "timeouts": stats.timeouts,
        "blocked_offers": stats.blocked_offers,
        "duplicate_acks": stats.duplicate_acks,
        "malformed_acks": stats.malformed_acks,
        "drop_reasons": dict(sorted(Counter(r for r in columns.drop_reason if r).items())),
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


def run_metrics(outcome: SimOutcome, columns: RunColumns | None = None) -> dict[str, Any]:
    """`columns`: run_columns(outcome.fabric), if already built."""
    fabric = outcome.fabric
    columns = columns if columns is not None else run_columns(fabric)
    receiver = fabric.receiver
    agents: dict[str, dict[str, Any]] = {}
    for agent, uploader in fabric.uploaders.items():
        r = receiver.inboxes[agent].stats
        agents[str(agent)] = agent_metrics(
            uploader,
            columns.agent_records(agent),
            columns.traces[agent],
            r.inserted,
            r.duplicates,
            r.malformed,
            outcome.end_s,
        )
        if outcome.agent_metrics and agent in outcome.agent_metrics:
            agents[str(agent)].update(outcome.agent_metrics[agent])
    overall: dict[str, Any] = {key: sum(a[key] for a in agents.values()) for key in _SUMMED}
    overall.update({key: max(a[key] for a in agents.values()) for key in _MAXED})
    generated = overall["keyframes_generated"]
    overall["cloud_input_kf_ratio"] = overall["keyframes_inserted"] / generated if generated else 1.0
    overall["upload_latency_s"] = _latency_summary(_since_created(columns.records.acked_s, columns.records))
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
