"""A run's folder: run.json (status, seed, config hash, versions, wall time, metrics),
timeseries.parquet and messages.parquet. Written to a temporary sibling and renamed into place,
so a folder that exists is complete."""

import json
import os
import platform
import socket
from collections.abc import Callable
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from simulator import partial_folders
from simulator.code_digest import simulator_code_digest
from simulator.experiment.columns import RecordColumns, RunColumns, TraceColumns, run_columns
from simulator.input_files import os_error_message
from simulator.output_paths import OutputPathError, Replace, check_run_folder_target
from simulator.system.outcome import FATE_NAMES, Fate, LinkTrace, SimOutcome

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


def messages_table(columns: RecordColumns) -> pa.Table:
    """One row per keyframe."""
    offsets = pa.array(columns.attempt_offsets.astype(np.int32))
    fate_names = pa.array([FATE_NAMES[f] for f in Fate], pa.string())
    return pa.table(
        {
            "agent": pa.array(columns.agent, pa.int32()),
            "seq": pa.array(columns.seq, pa.int64()),
            "size_bytes": pa.array(columns.size_bytes, pa.int64()),
            "created_s": pa.array(columns.created_s),
            "attempt_times_s": pa.ListArray.from_arrays(offsets, pa.array(columns.attempt_times_s, pa.float64())),
            "attempt_fates": pa.ListArray.from_arrays(offsets, fate_names.take(pa.array(columns.attempt_fates))),
            "n_attempts": pa.array(np.diff(columns.attempt_offsets).astype(np.int32)),
            "inserted_s": _with_nulls(columns.inserted_s),
            "acked_s": _with_nulls(columns.acked_s),
            "dropped_s": _with_nulls(columns.dropped_s),
            "status": pa.array(columns.status, pa.string()),
            "drop_reason": pa.array(columns.drop_reason, pa.string()),
        }
    )


def _with_nulls(times_s: np.ndarray) -> pa.Array:
    """NaN (not yet) as a null, as the records' None."""
    return pa.array(times_s, mask=np.isnan(times_s))


def timeseries_table(traces: dict[int, TraceColumns], lt: LinkTrace) -> pa.Table:
    """Two kinds of rows: `queue` (every change of an agent's Q_t / M_edge) and `link` (samples)."""
    t, q, queue_bytes, fixed = (np.concatenate(c) for c in zip(*traces.values(), strict=True))
    agent = np.repeat(np.array(list(traces), np.int32), [len(c[0]) for c in traces.values()])
    n_queue, n_link = len(t), len(lt.t_s)

    def queue_rows(values: np.ndarray, kind: pa.DataType) -> pa.Array:
        return pa.concat_arrays([pa.array(values, kind), pa.nulls(n_link, kind)])

    def link_rows(values: list[Any], kind: pa.DataType) -> pa.Array:
        return pa.concat_arrays([pa.nulls(n_queue, kind), pa.array(values, kind)])

    return pa.table(
        {
            "t_s": pa.concat_arrays([pa.array(t), pa.array(lt.t_s, pa.float64())]),
            "kind": pc.if_else(pa.array(np.arange(n_queue + n_link) < n_queue), "queue", "link"),
            "agent": queue_rows(agent, pa.int32()),
            "q_t": queue_rows(q, pa.int32()),
            "queue_bytes": queue_rows(queue_bytes, pa.int64()),
            "m_edge_bytes": queue_rows(queue_bytes + fixed, pa.int64()),
            "link": link_rows(lt.link, pa.string()),
            "backlog_bytes": link_rows(lt.backlog_bytes, pa.float64()),
            "backlog_packets": link_rows(lt.backlog_packets, pa.int64()),
            "link_off": link_rows(lt.off, pa.bool_()),
            "served_bytes": link_rows(lt.served_bytes, pa.float64()),
        }
    )


def write_json(path: Path, data: dict[str, Any]) -> None:
    path.write_text(json.dumps(data, indent=2, sort_keys=False, allow_nan=False) + "\n")


def write_atomically(out_dir: Path, fill: Callable[[Path], None], *, replace: Replace = Replace.NOTHING) -> None:
    """Call `fill(tmp_dir)` then move tmp_dir to out_dir. `out_dir` must be missing, an empty folder, or
    what `replace` allows; anything else is refused before `fill` runs and again before the move
    (simulator.output_paths), so a typo never replaces a user's folder, file or device."""
    out_dir = Path(out_dir)
    check_run_folder_target(out_dir, replace=replace)
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        tmp = partial_folders.make_partial_folder(out_dir)  # (and removes those of killed runs)
    except OSError as exc:  # read-only, immutable, full, over-long: the folder asked for, and why
        raise OutputPathError(f"{out_dir} was not written: {os_error_message(exc)}") from None
    try:
        fill(tmp)
        check_run_folder_target(out_dir, replace=replace)  # it may have appeared while we ran
    except BaseException as exc:  # an error, SIGINT or SIGTERM: nothing half-written stays behind
        partial_folders.discard(tmp)
        if isinstance(exc, OSError):  # a full disk, a broken cache ...: which folder, and why
            raise OutputPathError(f"{out_dir} was not written: {os_error_message(exc)}") from None
        raise
    if out_dir.exists() and not _is_empty_folder(out_dir):
        old = partial_folders.claim(partial_folders.temporary_sibling(out_dir, "old"))
        os.replace(out_dir, old)
        os.replace(tmp, out_dir)
        partial_folders.discard(old)
    else:
        os.replace(tmp, out_dir)  # rename(2) replaces an empty folder
    partial_folders.release(tmp)


def _is_empty_folder(path: Path) -> bool:
    return path.is_dir() and next(path.iterdir(), None) is None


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
        "code_digest": simulator_code_digest(),  # which code wrote this folder (a sweep re-runs others)
        "started_at": started_at.astimezone(UTC).isoformat(timespec="seconds"),
        "host": socket.gethostname(),
        "wall_time_s": wall_time_s,
        "versions": package_versions(),
        "metrics": metrics,
        "config": config,
    }


def write_tables(
    folder: Path, outcome: SimOutcome, write_messages: bool = True, columns: RunColumns | None = None
) -> None:
    """`columns`: run_columns(outcome), if already built."""
    columns = columns if columns is not None else run_columns(outcome)
    pq.write_table(timeseries_table(columns.traces, outcome.link_trace), folder / "timeseries.parquet")
    if write_messages:
        pq.write_table(messages_table(columns.records), folder / "messages.parquet")


def now_utc() -> datetime:
    return datetime.now(UTC)
