"""A run's folder: run.json (status, seed, config hash, versions, wall time, metrics),
timeseries.parquet and messages.parquet. Written to a temporary sibling and renamed into place,
so a folder that exists is complete."""

import json
import os
import platform
import shutil
import socket
from collections.abc import Callable
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from simulator.net.link import FATE_NAMES, Fate
from simulator.system.fabric import NetworkFabric

VERSIONED_PACKAGES = (
    "slamsim",
    "simpy",
    "numpy",
    "pandas",
    "pyarrow",
    "pydantic",
    "opencv-python-headless",
    "gtsam",
    "pybullet",
    "evo",
)


def package_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def messages_table(fabric: NetworkFabric) -> pa.Table:
    records = fabric.records()
    fate_names = [FATE_NAMES[Fate(i)] for i in range(len(Fate))]
    return pa.table(
        {
            "agent": pa.array([r.agent for r in records], pa.int32()),
            "seq": pa.array([r.seq for r in records], pa.int64()),
            "size_bytes": pa.array([r.size_bytes for r in records], pa.int64()),
            "created_s": pa.array([r.created_s for r in records], pa.float64()),
            "attempt_times_s": pa.array([r.attempt_times for r in records], pa.list_(pa.float64())),
            "attempt_fates": pa.array(
                [[fate_names[f] for f in r.attempt_fates] for r in records], pa.list_(pa.string())
            ),
            "n_attempts": pa.array([len(r.attempt_times) for r in records], pa.int32()),
            "inserted_s": pa.array([r.inserted_s for r in records], pa.float64()),
            "acked_s": pa.array([r.acked_s for r in records], pa.float64()),
            "dropped_s": pa.array([r.dropped_s for r in records], pa.float64()),
            "status": pa.array([r.status for r in records], pa.string()),
            "drop_reason": pa.array([r.drop_reason for r in records], pa.string()),
        }
    )


def timeseries_table(fabric: NetworkFabric) -> pa.Table:
    """Two kinds of rows: `queue` (every change of an agent's Q_t / M_edge) and `link` (samples)."""
    t, kind, agent, q, qbytes, medge = [], [], [], [], [], []
    for a, uploader in fabric.uploaders.items():
        for t_s, q_t, queue_bytes, fixed in uploader.trace:
            t.append(t_s)
            kind.append("queue")
            agent.append(a)
            q.append(q_t)
            qbytes.append(queue_bytes)
            medge.append(queue_bytes + fixed)
    lt = fabric.link_trace
    n_link = len(lt.t_s)
    none = [None] * n_link
    return pa.table(
        {
            "t_s": pa.array(t + lt.t_s, pa.float64()),
            "kind": pa.array(kind + ["link"] * n_link, pa.string()),
            "agent": pa.array(agent + none, pa.int32()),
            "q_t": pa.array(q + none, pa.int32()),
            "queue_bytes": pa.array(qbytes + none, pa.int64()),
            "m_edge_bytes": pa.array(medge + none, pa.int64()),
            "link": pa.array([None] * len(t) + lt.link, pa.string()),
            "backlog_bytes": pa.array([None] * len(t) + lt.backlog_bytes, pa.float64()),
            "backlog_packets": pa.array([None] * len(t) + lt.backlog_packets, pa.int64()),
            "link_off": pa.array([None] * len(t) + lt.off, pa.bool_()),
            "served_bytes": pa.array([None] * len(t) + lt.served_bytes, pa.float64()),
        }
    )


def write_json(path: Path, data: dict[str, Any]) -> None:
    path.write_text(json.dumps(data, indent=2, sort_keys=False, allow_nan=False) + "\n")


def write_atomically(out_dir: Path, fill: Callable[[Path], None]) -> None:
    """Call `fill(tmp_dir)` then move tmp_dir to out_dir, replacing an older folder."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_dir.with_name(f".{out_dir.name}.partial-{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    try:
        fill(tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out_dir.exists():
        old = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
        os.replace(out_dir, old)
        os.replace(tmp, out_dir)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, out_dir)


def run_record(
    *,
    scenario_name: str,
    seed: int,
    config_hash: str,
    config: dict[str, Any],
    status: str,
    failure_cause: str | None,
    wall_time_s: float,
    metrics: dict[str, Any],
    started_at: datetime,
) -> dict[str, Any]:
    return {
        "scenario": scenario_name,
        "status": status,
        "failure_cause": failure_cause,
        "seed": seed,
        "config_hash": config_hash,
        "started_at": started_at.astimezone(UTC).isoformat(timespec="seconds"),
        "host": socket.gethostname(),
        "wall_time_s": wall_time_s,
        "versions": package_versions(),
        "metrics": metrics,
        "config": config,
    }


def write_tables(folder: Path, fabric: NetworkFabric, write_messages: bool = True) -> None:
    pq.write_table(timeseries_table(fabric), folder / "timeseries.parquet")
    if write_messages:
        pq.write_table(messages_table(fabric), folder / "messages.parquet")


def now_utc() -> datetime:
    return datetime.now(UTC)
