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
from collections.abc import Iterable
from dataclasses import asdict
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from scipy.optimize import nnls

from simulator.errors import DataError
from simulator.slam.stage_log import Stage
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
from simulator.system.cost_model import DECODE, ENCODE, FLOOR_S, TRACKING, CostModel, FitQuality, StageCost, term_value
from simulator.system.replay_cache import frontend_replays, single_threaded_opencv
from simulator.world.sequences import open_sequence

log = logging.getLogger(__name__)

# Terms beside each stage's own counts, where the cost of a unit of work grows with what it works on.
# An iSAM2 step's re-eliminated and relinearised variables cost more in a larger graph: the top of the
# Bayes tree holds the loops' fill-in, and QR on a clique grows with its size (a rebuild after a batch,
# every variable re-eliminated, cost 119 us a variable at 221 nodes, 251 us at 593 and 325 us at 791 in
# the calibration of 2026-12-16 22:08). The same product for the batch optimisation fitted the
# calibration better but predicted the smaller graphs of another run worse, so the batch stays linear.
PRODUCT_TERMS: dict[str, tuple[str, ...]] = {
    str(Stage.GRAPH_UPDATE): ("variables_reeliminated*graph_nodes", "variables_relinearized*graph_nodes"),
}


class Part(StrEnum):
    """What a calibration times: the frontend per frame, the codecs per keyframe, or the backend's stages.
    Timing one part again after a change to it, and fitting its calls with the others' earlier ones
    (`--refit A B`), costs that part's time only."""

    TRACKING = "tracking"
    CODECS = "codecs"
    BACKEND = "backend"


def part_of(stage: str) -> Part:
    if stage == TRACKING:
        return Part.TRACKING
    return Part.CODECS if stage in (ENCODE, DECODE) else Part.BACKEND


def only_parts(
    samples: list[StageSample], info: dict[str, Any], parts: Iterable[Part]
) -> tuple[list[StageSample], dict[str, Any]]:
    """The calls of the `parts` only; each workload's entry says which parts it still gives."""
    keep = {str(p) for p in parts}
    workload = [{**w, "parts": sorted(keep & set(w.get("parts", [str(p) for p in Part])))}
                for w in info.get("workload", [])]
    return [s for s in samples if part_of(s.stage) in keep], {**info, "workload": workload}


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


def fit_stage(samples: list[StageSample], products: tuple[str, ...] = ()) -> StageCost:
    """Seconds = sum(coefficient x term), coefficients >= 0, minimising relative squared error. The terms
    are the stage's counts and the `products` (`a*b`) named for it."""
    counts = {k for s in samples for k, v in s.work.items() if v}
    names = sorted(counts | {p for p in products if any(term_value(p, s.work) for s in samples)})
    work = np.array([[term_value(k, s.work) for k in names] for s in samples], dtype=np.float64)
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
    stages = {name: fit_stage(rows, PRODUCT_TERMS.get(name, ())) for name, rows in sorted(by_stage.items())}
    medians = ", ".join(f"{n} {c.fit.measured_median_s * 1e3:.2f} ms" for n, c in stages.items() if c.fit)
    notes = f"calibrated {info.get('created', '')}; measured medians per call: {medians}"
    return CostModel(stages, host=host, notes=notes, info=info)


def host_name() -> str:
    return f"{socket.gethostname()} ({platform.machine()}, {platform.python_version()}, {os.cpu_count()} cores)"


def collect_samples(
    workloads: list[SystemSpec],
    repeats: int = 2,
    tracking_frames: int = 600,
    codec_every: int = 10,
    parts: frozenset[Part] = frozenset(Part),
) -> tuple[list[StageSample], dict[str, Any]]:
    """Time every stage of the `parts` on every workload, `repeats` passes, each call's minimum kept."""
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
        entry: dict[str, Any] = {
            "scenario": spec.name, "sequences": [str(d) for d in dirs], "parts": sorted(str(p) for p in parts),
        }
        with single_threaded_opencv():
            for agent, directory in enumerate(dirs if Part.TRACKING in parts else []):
                sequence = open_sequence(directory)
                samples += minimum_over_repeats(
                    [time_tracking(sequence, spec.frontend, agent, tracking_frames, check) for _ in range(repeats)]
                )
            for replay in replays if Part.CODECS in parts else []:
                samples += minimum_over_repeats(
                    [time_codecs(replay, spec.frontend, codec_every, check) for _ in range(repeats)]
                )
            if Part.BACKEND in parts:
                config = seeded_backend_config(spec)
                passes = [time_backend(replays, config, vocabulary, check) for _ in range(repeats)]
                samples += minimum_over_repeats([p[0] for p in passes])
                backend, stats = passes[-1][1], passes[-1][2]
                samples += minimum_over_repeats([time_gnc_snapshots(backend, check) for _ in range(repeats)])
                entry.update(asdict(stats))
        described.append(entry)
        log.info("calibration workload %s: %s", spec.name, entry)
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
    parts: frozenset[Part] = frozenset(Part),
) -> CostModel:
    """Time the workloads and fit; the timed calls go to `samples_out` (to re-fit without re-timing)."""
    samples, info = collect_samples(workloads, repeats, tracking_frames, codec_every, parts)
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


def merge_samples(parts: list[tuple[list[StageSample], dict[str, Any]]]) -> tuple[list[StageSample], dict[str, Any]]:
    """The timed calls of several calibrations (workloads timed in separate processes) as one: their
    workloads listed together, each part's machine load kept."""
    if len(parts) == 1:
        return parts[0]
    samples = [s for part, _ in parts for s in part]
    infos = [info for _, info in parts]
    info = {
        **infos[0],
        "created": max(str(i.get("created", "")) for i in infos),
        "workload": [w for i in infos for w in i.get("workload", [])],
        "machine_load": [i.get("machine_load") for i in infos],
    }
    return samples, info

