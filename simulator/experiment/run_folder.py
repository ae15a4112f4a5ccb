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
import pyarrow.parquet as pq

from simulator import partial_folders
from simulator.code_digest import simulator_code_digest
from simulator.experiment.columns import RecordColumns, RunColumns, TraceColumns, run_columns
from simulator.input_files import os_error_message
from simulator.output_paths import OutputPathError, Replace, check_run_folder_target
from simulator.system.outcome import FATE_NAMES, ComputeSeries, Fate, LinkTrace, SimOutcome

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


def timeseries_table(
    traces: dict[int, TraceColumns], lt: LinkTrace, compute: ComputeSeries | None = None
) -> pa.Table:
    """Kinds of rows: `queue` (every change of an agent's Q_t / M_edge), `link` (samples), and in SLAM
    runs `frame_skipped` (agent, frame) and `cloud_backlog` (every change of the backend's backlog)."""
    t, q, queue_bytes, fixed = (np.concatenate(c) for c in zip(*traces.values(), strict=True))
    agent = np.repeat(np.array(list(traces), np.int32), [len(c[0]) for c in traces.values()])
    compute = compute or ComputeSeries()
    skips, backlog = compute.frames_skipped, compute.cloud_backlog
    sizes = (len(t), len(lt.t_s), len(skips), len(backlog))  # the four kinds, in this order

    def rows(kind: pa.DataType, **blocks: Any) -> pa.Array:
        """A column: the given kinds' values (queue=, link=, skip=, backlog=), nulls elsewhere."""
        parts = [blocks.get(name) for name in ("queue", "link", "skip", "backlog")]
        return pa.concat_arrays([pa.nulls(n, kind) if v is None else pa.array(v, kind)
                                 for v, n in zip(parts, sizes, strict=True)])

    names = ("queue", "link", "frame_skipped", "cloud_backlog")
    kinds = [k for k, n in zip(names, sizes, strict=True) for _ in range(n)]
    return pa.table(
        {
            "t_s": rows(pa.float64(), queue=t, link=lt.t_s, skip=[s[1] for s in skips],
                        backlog=[b[0] for b in backlog]),
            "kind": pa.array(kinds, pa.string()),
            "agent": rows(pa.int32(), queue=agent, skip=[s[0] for s in skips]),
            "q_t": rows(pa.int32(), queue=q),
            "queue_bytes": rows(pa.int64(), queue=queue_bytes),
            "m_edge_bytes": rows(pa.int64(), queue=queue_bytes + fixed),
            "link": rows(pa.string(), link=lt.link),
            "backlog_bytes": rows(pa.float64(), link=lt.backlog_bytes),
            "backlog_packets": rows(pa.int64(), link=lt.backlog_packets),
            "link_off": rows(pa.bool_(), link=lt.off),
            "served_bytes": rows(pa.float64(), link=lt.served_bytes),
            "frame": rows(pa.int64(), skip=[s[2] for s in skips]),
            "cloud_backlog": rows(pa.int32(), backlog=[b[1] for b in backlog]),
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
    calibration: dict[str, str] | None = None,
) -> dict[str, Any]:
    """`calibration`: the cost model a SLAM run used (file and digest; cost_model.calibration_identity)."""
    return {
        "scenario": scenario_name,
        "status": status,
        "failure_cause": failure_cause,
        "seed": seed,
        "config_hash": config_hash,
        "code_digest": simulator_code_digest(),  # which code wrote this folder (a sweep re-runs others)
        "calibration": calibration,  # which cost model timed it (a sweep re-runs a point if it changed)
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
    pq.write_table(timeseries_table(columns.traces, outcome.link_trace, outcome.compute),
                   folder / "timeseries.parquet")
    if write_messages:
        pq.write_table(messages_table(columns.records), folder / "messages.parquet")


def now_utc() -> datetime:
    return datetime.now(UTC)
