"""`slamsim calibrate`: time the real code on realistic workloads and fit the cost model, one fit per stage.

Per stage, non-negative least squares of the measured CPU seconds on the stage's own work counts
(`calls` gives the per-call cost), each call weighted by 1 / its time so that the fit minimises
relative error (a 50 us grid update counts as much as a 200 ms batch optimisation). The fit's
quality on the calls it saw (R², median and 95th-percentile relative error) is stored with it.
How the workload is timed, and how load on a shared machine is kept out: `calibration_workload`.
"""

import json
import logging
import os
import platform
import socket
import time
from collections import defaultdict
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from scipy.optimize import nnls

from simulator.errors import DataError
from simulator.system.calibration_workload import (
    CpuCheck,
    StageSample,
    minimum_over_repeats,
    time_backend,
    time_codecs,
    time_gnc_snapshots,
    time_tracking,
)
from simulator.system.config import SystemSpec
from simulator.system.cost_model import FLOOR_S, CostModel, FitQuality, StageCost
from simulator.system.replay_cache import frontend_replays, single_threaded_opencv
from simulator.world.tum import TumSequence

log = logging.getLogger(__name__)

def fit_quality(predicted: np.ndarray, measured: np.ndarray) -> FitQuality:
    residual = predicted - measured
    total = float(np.sum((measured - measured.mean()) ** 2))
    rel = np.abs(residual) / np.maximum(measured, FLOOR_S)
    return FitQuality(
        samples=int(measured.size),
        r2=1.0 - float(np.sum(residual**2)) / total if total > 0 else 1.0,
        median_rel_error=float(np.median(rel)),
        p95_rel_error=float(np.percentile(rel, 95)),
        measured_median_s=float(np.median(measured)),
    )


def fit_stage(samples: list[StageSample]) -> StageCost:
    """Seconds = sum(coefficient x count), coefficients >= 0, minimising relative squared error."""
    names = sorted({k for s in samples for k, v in s.work.items() if v})
    work = np.array([[s.work.get(k, 0.0) for k in names] for s in samples], dtype=np.float64)
    seconds = np.array([s.seconds for s in samples], dtype=np.float64)
    weight = 1.0 / np.maximum(seconds, FLOOR_S)
    scale = np.maximum(np.abs(work).max(axis=0), 1e-12)  # conditioning: columns scaled to [0, 1]
    coef, _ = nnls(work * weight[:, None] / scale, seconds * weight)
    coef = coef / scale
    quality = fit_quality(work @ coef, seconds)
    return StageCost({k: float(c) for k, c in zip(names, coef, strict=True) if c > 0}, quality)


def fit_model(samples: list[StageSample], host: str, info: dict[str, Any]) -> CostModel:
    by_stage: dict[str, list[StageSample]] = defaultdict(list)
    for s in samples:
        by_stage[s.stage].append(s)
    stages = {name: fit_stage(rows) for name, rows in sorted(by_stage.items())}
    medians = ", ".join(f"{n} {c.fit.measured_median_s * 1e3:.2f} ms" for n, c in stages.items() if c.fit)
    notes = f"calibrated {info.get('created', '')}; measured medians per call: {medians}"
    return CostModel(stages, host=host, notes=notes, info=info)


def host_name() -> str:
    return f"{socket.gethostname()} ({platform.machine()}, {platform.python_version()}, {os.cpu_count()} cores)"


def collect_samples(
    workloads: list[SystemSpec], repeats: int = 2, tracking_frames: int = 600, codec_every: int = 10
) -> tuple[list[StageSample], dict[str, Any]]:
    """Time every stage on every workload, `repeats` passes, each call's minimum kept."""
    from simulator.system.run_vocabulary import run_vocabulary
    from simulator.system.slam_run import seeded_backend_config, seeded_frontend_config, sequence_dirs

    samples: list[StageSample] = []
    described = []
    check = CpuCheck()
    load_before = os.getloadavg()
    started = time.perf_counter()
    for spec in workloads:
        dirs = sequence_dirs(spec, None)
        replays = frontend_replays(dirs, seeded_frontend_config(spec))
        vocabulary = run_vocabulary(spec, dirs)
        with single_threaded_opencv():
            for agent, directory in enumerate(dirs):
                sequence = TumSequence(directory)
                samples += minimum_over_repeats(
                    [time_tracking(sequence, spec.frontend, agent, tracking_frames, check) for _ in range(repeats)]
                )
            for replay in replays:
                samples += minimum_over_repeats(
                    [time_codecs(replay, spec.frontend, codec_every, check) for _ in range(repeats)]
                )
            passes = [time_backend(replays, seeded_backend_config(spec), vocabulary, check) for _ in range(repeats)]
            samples += minimum_over_repeats([p[0] for p in passes])
            backend, stats = passes[-1][1], passes[-1][2]
            samples += minimum_over_repeats([time_gnc_snapshots(backend, check) for _ in range(repeats)])
        described.append({"scenario": spec.name, "sequences": [str(d) for d in dirs], **asdict(stats)})
        log.info("calibration workload %s: %s", spec.name, stats)
    info = {
        "created": time.strftime("%Y-%m-%d %H:%M:%S"),
        "clock": "time.thread_time (OpenCV on one thread), minimum of repeated passes",
        "repeats": repeats,
        "workload": described,
        "machine_load": {
            "loadavg_before": [round(x, 2) for x in load_before],
            "loadavg_after": [round(x, 2) for x in os.getloadavg()],
            "process_over_thread_cpu": round(check.ratio, 4),
            "wall_s": round(time.perf_counter() - started, 1),
        },
    }
    return samples, info


def calibrate(
    workloads: list[SystemSpec],
    repeats: int = 2,
    tracking_frames: int = 600,
    codec_every: int = 10,
    samples_out: Path | None = None,
) -> CostModel:
    """Time the workloads and fit; the timed calls go to `samples_out` (to re-fit without re-timing)."""
    samples, info = collect_samples(workloads, repeats, tracking_frames, codec_every)
    if samples_out is not None:
        save_samples(samples, info, samples_out)
    return fit_model(samples, host_name(), info)


def save_samples(samples: list[StageSample], info: dict[str, Any], path: Path) -> None:
    table = pa.table({
        "stage": pa.array([s.stage for s in samples], pa.string()),
        "keyframe": pa.array([s.keyframe for s in samples], pa.int64()),
        "seconds": pa.array([s.seconds for s in samples], pa.float64()),
        "work": pa.array([json.dumps(s.work, sort_keys=True) for s in samples], pa.string()),
    }).replace_schema_metadata({"slamsim_calibration_info": json.dumps(info)})
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)


def load_samples(path: Path) -> tuple[list[StageSample], dict[str, Any]]:
    try:
        table = pq.read_table(path)
        info = json.loads((table.schema.metadata or {})[b"slamsim_calibration_info"])
        rows = table.to_pylist()
    except (OSError, KeyError, ValueError, pa.ArrowException) as exc:
        raise DataError(f"{path}: not a slamsim calibration samples file ({exc})") from None
    return [StageSample(r["stage"], json.loads(r["work"]), r["seconds"], r["keyframe"]) for r in rows], info
