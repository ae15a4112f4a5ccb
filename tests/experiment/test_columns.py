"""messages.parquet and timeseries.parquet hold exactly the records and Q_t traces of the run."""

import math

import pyarrow.parquet as pq

from simulator.experiment.columns import run_columns
from simulator.experiment.metrics import run_metrics
from simulator.experiment.run_folder import write_tables
from simulator.experiment.runner import simulate
from simulator.system.outcome import FATE_NAMES
from tests.net.helpers import scenario

# drops by policy and by retry cap, retransmissions, corrupt copies and keyframes still queued at the end
MIXED = scenario(
    seed=3,
    agents=3,
    duration_s=30,
    drain_s=1,
    synthetic={"arrival": "poisson", "size_distribution": "lognormal", "std_size_mb": 0.1},
    link={"uplink": {"bandwidth_mbps": 8, "corrupt_rate": 0.2, "loss": {"model": "bernoulli", "rate": 0.2}}},
    protocol={"max_retries": 1, "budget_mb": 2, "policy": "drop_oldest", "window": 2},
)


def optional(value):
    return None if value is None or (isinstance(value, float) and math.isnan(value)) else value


def test_tables_hold_every_record_field_and_trace_step(tmp_path):
    out = simulate(MIXED)
    write_tables(tmp_path, out)
    rows = pq.read_table(tmp_path / "messages.parquet").to_pylist()
    records = out.records()
    assert {r.status for r in records} == {"acked", "dropped", "queued"}
    assert {r.drop_reason for r in records} >= {"queue_full_drop_oldest", "retries_exhausted"}
    assert len(rows) == len(records)
    for row, r in zip(rows, records, strict=True):
        assert (row["agent"], row["seq"], row["size_bytes"], row["created_s"]) == (
            r.agent,
            r.seq,
            r.size_bytes,
            r.created_s,
        )
        assert row["attempt_times_s"] == r.attempt_times and row["n_attempts"] == len(r.attempt_times)
        assert row["attempt_fates"] == [FATE_NAMES[f] for f in r.attempt_fates]
        assert (row["inserted_s"], row["acked_s"], row["dropped_s"]) == (r.inserted_s, r.acked_s, r.dropped_s)
        assert (row["status"], row["drop_reason"]) == (r.status, r.drop_reason)
    series = pq.read_table(tmp_path / "timeseries.parquet").to_pandas()
    queue = series[series["kind"] == "queue"]
    expected = [(a, *step) for a, agent in out.agents.items() for step in agent.queue_trace]
    got = zip(queue["agent"], queue["t_s"], queue["q_t"], queue["queue_bytes"], queue["m_edge_bytes"], strict=True)
    assert [(a, t, q, b, m - b) for a, t, q, b, m in got] == expected
    links = series[series["kind"] == "link"]
    assert len(links) == len(out.link_trace.t_s) and links["agent"].isna().all()


def test_agent_metrics_read_each_agents_own_rows():
    out = simulate(MIXED)
    columns = run_columns(out)
    metrics = run_metrics(out, columns)
    for agent, uploader in out.agents.items():
        own = columns.agent_records(agent)
        assert own.seq == [r.seq for r in uploader.records]
        assert own.attempt_times_s == [t for r in uploader.records for t in r.attempt_times]
        assert own.attempt_offsets[0] == 0 and own.attempt_offsets[-1] == len(own.attempt_times_s)
        m = metrics["agents"][str(agent)]
        assert m["keyframes_generated"] == len(uploader.records)
        assert m["keyframes_acked"] == sum(r.status == "acked" for r in uploader.records)
        assert m["keyframes_dropped"] == sum(r.status == "dropped" for r in uploader.records)
        assert m["keyframes_queued_at_end"] == uploader.queue_trace[-1][1]  # the last Q_t
        latencies = sorted(r.acked_s - r.created_s for r in uploader.records if r.acked_s is not None)
        assert m["upload_latency_s"]["max"] == latencies[-1]
    assert optional(metrics["upload_latency_s"]["max"]) == max(
        r.acked_s - r.created_s for r in out.records() if r.acked_s is not None
    )
