"""summary.parquet / summary.csv: one row per sweep point, its axis values and key metrics.

Core columns are always there; the SLAM system's metrics (APE, RPE, loops, tracking time) appear
only when some run reports them, so link-only summaries stay narrow.
"""

import math
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow.parquet as pq

from simulator.experiment.store import SweepStore
from simulator.experiment.summary_columns import (
    AGENT_METRICS,
    CORE_METRICS,
    LATENCY_KEYS,
    MAP_METRICS,
    OPTIONAL_METRICS,
)
from simulator.experiment.sweep import Sweep, SweepPoint
from simulator.partial_folders import temporary_sibling


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def offered_load_mbps(run_dir: Path, record: dict[str, Any]) -> float | None:
    """Keyframe bytes generated per second per uplink, in Mbit/s (from messages.parquet): the load the
    bandwidth figure compares with the uplink's capacity."""
    path = run_dir / "messages.parquet"
    config = record.get("config", {})
    duration = float(config.get("duration_s") or 0.0)
    uplinks = [k for k in record.get("metrics", {}).get("links", {}) if k.startswith("uplink/")]
    if not path.exists() or duration <= 0 or not uplinks:
        return None
    sizes = pq.read_table(path, columns=["size_bytes"]).column("size_bytes").to_pylist()
    return float(sum(sizes)) * 8 / duration / 1e6 / len(uplinks)


def point_row(sweep: Sweep, store: SweepStore, point: SweepPoint) -> dict[str, Any]:
    run_dir = store.run_dir(point)
    row: dict[str, Any] = {"sweep": sweep.name, "experiment": str(sweep.experiment), "point": point.index,
                           "repeat": point.repeat}
    row.update(point.axis_values)
    row.update(scenario=point.scenario_name, source=point.source, seed=point.seed, config_hash=point.config_hash,
               run_dir=str(run_dir.relative_to(store.root)))
    record = store.record(point)
    error = store.error(point) if record is None else None
    row["status"] = record["status"] if record else ("failed" if error else "missing")
    row["failure_cause"] = record.get("failure_cause") if record else None
    row["error"] = error.get("error") if error else None
    row["wall_time_s"] = (record or error or {}).get("wall_time_s")
    metrics: dict[str, Any] = record.get("metrics", {}) if record else {}
    for key in CORE_METRICS:
        row[key] = _finite(metrics.get(key))
    latency = metrics.get("upload_latency_s") or {}
    for key in LATENCY_KEYS:
        row[f"upload_latency_{key}_s"] = _finite(latency.get(key))
    row["offered_load_mbps"] = offered_load_mbps(run_dir, record) if record else None
    for key in OPTIONAL_METRICS:
        if key in metrics:
            row[key] = _finite(metrics[key])
    for key in MAP_METRICS:
        if key in (metrics.get("map") or {}):
            row[f"map_{key}"] = _finite(metrics["map"][key])
    for agent, values in sorted(metrics.get("agents", {}).items(), key=lambda kv: int(kv[0])):
        for key in AGENT_METRICS:
            if key in values:
                row[f"agent{agent}_{key}"] = _finite(values[key])
    return row


def _one_type_per_column(frame: pd.DataFrame) -> pd.DataFrame:
    """Parquet columns have one type: an axis whose labels mix kinds (1, "one", true) is written as text."""
    for column in frame.columns:
        if frame[column].dtype != object:
            continue
        kinds = {_kind(v) for v in frame[column] if v is not None and not (isinstance(v, float) and math.isnan(v))}
        if len(kinds) > 1:
            frame[column] = [None if v is None else str(v) for v in frame[column]]
    return frame


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "bool"
    return "number" if isinstance(value, int | float) else type(value).__name__


def build_summary(sweep: Sweep, store: SweepStore) -> pd.DataFrame:
    rows = [point_row(sweep, store, p) for p in sweep.points]
    frame = _one_type_per_column(pd.DataFrame(rows))
    agent_columns = [c for c in frame.columns if c.startswith("agent")]
    others = [c for c in frame.columns if c not in agent_columns]
    return frame[others + sorted(agent_columns, key=_agent_sort_key)]


def _agent_sort_key(column: str) -> tuple[int, str]:
    number, _, rest = column[len("agent"):].partition("_")
    return (int(number) if number.isdigit() else 0, rest)


def write_summary(frame: pd.DataFrame, root: Path) -> tuple[Path, Path]:
    """Both files through temporary names of this process (two sweeps into one folder never share
    one), renamed into place; a failed write leaves no temporary behind."""
    parquet, csv = root / "summary.parquet", root / "summary.csv"
    tmp_parquet, tmp_csv = (temporary_sibling(p, "tmp") for p in (parquet, csv))
    try:
        frame.to_parquet(tmp_parquet, index=False)
        frame.to_csv(tmp_csv, index=False)
        tmp_parquet.replace(parquet)
        tmp_csv.replace(csv)
    finally:
        tmp_parquet.unlink(missing_ok=True)
        tmp_csv.unlink(missing_ok=True)
    return parquet, csv
