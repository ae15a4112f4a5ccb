"""`slamsim calibrate`: time the real code on this machine and fit the cost model.

For each operation, non-negative least squares of the measured seconds on the operation counts the
code reports (plus an intercept), over every call made while running the frontend and the backend on
the given sequences. The fit's relative error is stored in the notes so a user can judge it.
"""

import logging
import platform
import socket
import time
from pathlib import Path

import numpy as np
from scipy.optimize import nnls

from simulator.slam.backend import CloudBackend
from simulator.slam.backend_config import BackendConfig
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.packet import decode_keyframe
from simulator.slam.vocabulary import Vocabulary
from simulator.system.cost_model import CostModel, LinearCost
from simulator.system.replay_cache import WORK_FIELDS, FrontendReplay, frontend_replay

log = logging.getLogger(__name__)

BACKEND_FIELDS = (
    "bow_postings",
    "candidates_verified",
    "descriptor_pairs",
    "ransac_iterations",
    "graph_nodes",
    "variables_reeliminated",
    "batch_iterations",
    "grid_cells_updated",
    "keyframes_reintegrated",
)


def fit_linear(features: dict[str, np.ndarray], seconds: np.ndarray) -> tuple[LinearCost, float]:
    """NNLS fit of seconds on an intercept plus the named counts; returns the cost and its relative RMS error."""
    names = [k for k, v in features.items() if np.any(v)]
    columns = [np.ones_like(seconds)] + [np.asarray(features[k], dtype=np.float64) for k in names]
    A = np.stack(columns, axis=1)
    scale = np.maximum(A.max(axis=0), 1e-12)  # conditioning: fit on columns scaled to [0, 1]
    coef, _ = nnls(A / scale, seconds)
    coef = coef / scale
    predicted = A @ coef
    rel = float(np.sqrt(np.mean((predicted - seconds) ** 2)) / max(float(np.mean(seconds)), 1e-12))
    return LinearCost(float(coef[0]), {k: float(c) for k, c in zip(names, coef[1:], strict=True)}), rel


def calibrate(
    sequences: list[Path],
    vocabulary: Vocabulary,
    frontend: FrontendConfig | None = None,
    backend: BackendConfig | None = None,
    max_frames: int | None = None,
) -> CostModel:
    frontend = frontend or FrontendConfig()
    backend = backend or BackendConfig()
    replays: list[FrontendReplay] = [
        frontend_replay(path, frontend, agent, max_frames=max_frames) for agent, path in enumerate(sequences)
    ]
    track_s = np.concatenate([r.track_s for r in replays])
    work = {k: np.concatenate([r.work[k] for r in replays]) for k in WORK_FIELDS}
    tracking, tracking_err = fit_linear(work, track_s)
    encode, encode_err = fit_linear(
        {"raw_bytes": np.concatenate([r.raw_bytes for r in replays])}, np.concatenate([r.encode_s for r in replays])
    )
    cloud = CloudBackend(backend, vocabulary)
    decode_rows: list[tuple[int, float]] = []
    insert_rows: list[tuple[int, int, float]] = []
    backend_rows: list[tuple[dict[str, float], float]] = []
    for replay in replays:
        for seq in range(replay.n_keyframes):
            data = replay.packet(seq)
            t0 = time.perf_counter()
            kf = decode_keyframe(data)
            decode_rows.append((len(data), time.perf_counter() - t0))
            t0 = time.perf_counter()
            cloud.insert(kf)
            insert_rows.append((len(kf.descriptors), kf.depth_m.size, time.perf_counter() - t0))
            t0 = time.perf_counter()
            report = cloud.process(kf)
            backend_rows.append(({k: float(v) for k, v in vars(report.work).items()}, time.perf_counter() - t0))
    decode, decode_err = fit_linear(
        {"packet_bytes": np.array([r[0] for r in decode_rows], float)}, np.array([r[1] for r in decode_rows])
    )
    insert, insert_err = fit_linear(
        {
            "keypoints": np.array([r[0] for r in insert_rows], float),
            "pixels": np.array([r[1] for r in insert_rows], float),
        },
        np.array([r[2] for r in insert_rows]),
    )
    backend_cost, backend_err = fit_linear(
        {k: np.array([r[0].get(k, 0.0) for r in backend_rows]) for k in BACKEND_FIELDS},
        np.array([r[1] for r in backend_rows]),
    )
    notes = (
        f"calibrated {time.strftime('%Y-%m-%d')} on {len(track_s)} frames, {len(decode_rows)} keyframes of "
        f"{', '.join(p.name for p in sequences)}; relative RMS fit error: tracking {tracking_err:.2f}, "
        f"encode {encode_err:.2f}, decode {decode_err:.2f}, insert {insert_err:.2f}, backend {backend_err:.2f}; "
        f"measured medians: tracking {np.median(track_s) * 1e3:.1f} ms, backend "
        f"{np.median([r[1] for r in backend_rows]) * 1e3:.1f} ms"
    )
    log.info(notes)
    return CostModel(
        tracking=tracking,
        encode=encode,
        decode=decode,
        backend=backend_cost,
        insert=insert,
        host=f"{socket.gethostname()} ({platform.machine()}, {platform.python_version()})",
        notes=notes,
    )
