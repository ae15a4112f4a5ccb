"""Summary metrics of a run, overall and per agent, from its outcome (system.outcome.SimOutcome).

One function per family of metrics; `agent_metrics` merges the per-agent families and `run_metrics`
adds the overall ones. A new family is a function here and one line in `agent_metrics` (and its keys
in `_SUMMED` / `_MAXED` if the overall value is a sum or a maximum over agents).
"""

from collections import Counter
from typing import Any

import numpy as np

from simulator.experiment.columns import RecordColumns, RunColumns, TraceColumns, run_columns
from simulator.system.outcome import AgentOutcome, LinkOutcome, RecordStatus, SimOutcome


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


# --- per-agent families ---------------------------------------------------------------------------
def keyframe_metrics(agent: AgentOutcome, columns: RecordColumns) -> dict[str, Any]:
    """How each keyframe ended (edge's records) and what the cloud inserted (its own counters)."""
    generated = len(columns)
    status = columns.status
    dropped = status == RecordStatus.DROPPED
    inserted = agent.inbox.inserted
    return {
        "keyframes_generated": generated,
        "keyframes_acked": int(np.count_nonzero(status == RecordStatus.ACKED)),
        "keyframes_dropped": int(np.count_nonzero(dropped)),
        "keyframes_queued_at_end": int(np.count_nonzero(status == RecordStatus.QUEUED)),
        "keyframes_inserted": inserted,
        # dropped by the edge, yet a copy reached the cloud (a late copy, or every ACK lost before the retry cap)
        "keyframes_dropped_but_inserted": int(np.count_nonzero(dropped & ~np.isnan(columns.inserted_s))),
        "duplicates_received": agent.inbox.duplicates,
        "duplicates_inserted": agent.duplicates_inserted,
        "malformed_rejected": agent.inbox.malformed,
        "cloud_input_kf_ratio": inserted / generated if generated else 1.0,
        "drop_reasons": dict(sorted(Counter(str(r) for r in columns.drop_reason if r).items())),
    }


def queue_metrics(trace: TraceColumns, end_s: float) -> dict[str, Any]:
    """Q_t and M_edge over the run (eq. 1), from the exact step function."""
    times, q, queue_bytes, fixed = trace
    return {
        "q_max": int(q.max()) if q.size else 0,
        "q_p99": time_weighted_percentile(times, q.astype(np.float64), end_s, 99.0),
        "m_edge_max_bytes": int((queue_bytes + fixed).max()) if q.size else 0,
        "queue_max_bytes": int(queue_bytes.max()) if q.size else 0,
    }


def latency_metrics(columns: RecordColumns) -> dict[str, Any]:
    return {
        "upload_latency_s": _latency_summary(_since_created(columns.acked_s, columns)),
        "insert_latency_s": _latency_summary(_since_created(columns.inserted_s, columns)),
    }


def sending_metrics(agent: AgentOutcome) -> dict[str, Any]:
    """The edge's sending and ACK counters."""
    stats = agent.uploader
    return {
        "attempts": stats.attempts,
        "retransmissions": stats.retransmissions,
        "timeouts": stats.timeouts,
        "blocked_offers": stats.blocked_offers,
        "duplicate_acks": stats.duplicate_acks,
        "late_acks": stats.late_acks,
        "malformed_acks": stats.malformed_acks,
    }


def agent_metrics(agent: AgentOutcome, columns: RecordColumns, trace: TraceColumns, end_s: float) -> dict[str, Any]:
    """`columns` and `trace`: the agent's records and Q_t trace as columns (RunColumns)."""
    return {
        **keyframe_metrics(agent, columns),
        **queue_metrics(trace, end_s),
        **latency_metrics(columns),
        **sending_metrics(agent),
        **agent.slam,
    }


# --- links ------------------------------------------------------------------------------------------
def link_metrics(link: LinkOutcome) -> dict[str, Any]:
    s = link.stats
    capacity = link.capacity_bytes
    return {
        "messages_sent": s.messages_sent,
        "delivered": s.delivered,
        "lost": s.lost,
        "queue_full": s.queue_full,
        "corrupted": s.corrupted,
        "bytes_offered": s.bytes_offered,
        "bytes_served": link.bytes_served,
        "utilisation": link.bytes_served / capacity if capacity else None,
    }


_DOWNLINK_SUMMED = ("messages_sent", "delivered", "lost", "queue_full", "corrupted", "bytes_offered")


def links_metrics(outcome: SimOutcome) -> dict[str, Any]:
    """Each uplink (by name), and the downlinks' total (they carry only ACKs)."""
    links = {name: link_metrics(link) for name, link in outcome.uplinks.items()}
    downlinks = [link_metrics(link) for link in outcome.downlinks.values()]
    links["downlinks_total"] = {key: sum(d[key] for d in downlinks) for key in _DOWNLINK_SUMMED}
    return links


# --- the run ----------------------------------------------------------------------------------------
_SUMMED = (
    "keyframes_generated",
    "keyframes_acked",
    "keyframes_dropped",
    "keyframes_queued_at_end",
    "keyframes_inserted",
    "keyframes_dropped_but_inserted",
    "duplicates_received",
    "duplicates_inserted",
    "malformed_rejected",
    "attempts",
    "retransmissions",
    "timeouts",
    "blocked_offers",
    "duplicate_acks",
    "late_acks",
    "malformed_acks",
)
_MAXED = ("q_max", "q_p99", "m_edge_max_bytes", "queue_max_bytes")


def run_metrics(outcome: SimOutcome, columns: RunColumns | None = None) -> dict[str, Any]:
    """`columns`: run_columns(outcome), if already built."""
    columns = columns if columns is not None else run_columns(outcome)
    agents = {
        str(a): agent_metrics(agent, columns.agent_records(a), columns.traces[a], outcome.end_s)
        for a, agent in outcome.agents.items()
    }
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
    overall["links"] = links_metrics(outcome)
    overall.update(outcome.slam)
    overall["agents"] = agents
    return overall
