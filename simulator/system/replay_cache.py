"""Replay cache of the edge frontend's output, per (sequence, frontend settings, agent).

The downlink carries only ACKs, so what the frontend produces does not depend on the network: the
paper records once and replays the same input for every condition, and so do we. An entry holds the
per-frame results (pose, tracking state, operation counts, window bytes, measured time) and the
encoded keyframe packets. It is content-addressed, staged and sealed by the same manifest as the
frame cache, verified before use, and rebuilt if anything is missing or altered.
"""

import fcntl
import hashlib
import json
import logging
import shutil
import tempfile
import time
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from simulator.errors import CacheError
from simulator.paths import cache_dir
from simulator.slam.frontend import TrackingWork
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.packet import encode_keyframe, raw_size
from simulator.system.sequence_vo import frontend_for_sequence, track_frame
from simulator.world.cache import cache_key, discard, file_sha256, verify_entry, write_manifest
from simulator.world.sequences import open_sequence, sequence_lists

log = logging.getLogger(__name__)

REPLAY_VERSION = 1  # bump when the entry's layout changes
WORK_FIELDS = tuple(f.name for f in fields(TrackingWork))
# The code that decides what an entry holds: a change to any of these files is a new key.
FRONTEND_SOURCES = (
    "frontend.py",
    "frontend_config.py",
    "features.py",
    "local_map.py",
    "matching.py",
    "pose.py",
    "window_ba.py",
    "bundle_adjustment.py",
    "keypoint_depth.py",
    "stereo.py",
    "keyframe_selection.py",
    "packet.py",
    "keyframe.py",
    "../camera.py",
    "measurements.py",
    "../system/sequence_vo.py",  # the frontend a sequence gets
    "../world/tum.py",  # the camera defaults of real sequences
    "../world/euroc.py",  # stereo calibration and rectification
)


def frontend_code_digest() -> str:
    slam_dir = Path(__file__).resolve().parent.parent / "slam"
    digest = hashlib.sha256()
    for name in FRONTEND_SOURCES:
        path = slam_dir / name
        digest.update(name.encode())
        digest.update(path.read_bytes() if path.is_file() else b"missing")
    return digest.hexdigest()[:16]


@dataclass
class FrontendReplay:
    """Everything the edge produced for one sequence, frame by frame."""

    agent_id: int
    sequence_dir: Path
    timestamps_s: np.ndarray  # (N,) image timestamps
    poses: np.ndarray  # (N, 4, 4) the edge's camera-to-world estimates
    tracked: np.ndarray  # (N,) bool
    segment: np.ndarray  # (N,) int
    keyframe_index: np.ndarray  # (N,) int: keyframe seq made at this frame, -1 if none
    window_bytes: np.ndarray  # (N,) bytes held by the sliding window after the frame
    work: dict[str, np.ndarray]  # TrackingWork counts per frame
    track_s: np.ndarray  # (N,) measured wall time of Frontend.track
    packet_offsets: np.ndarray  # (K + 1,) offsets into packets.bin
    raw_bytes: np.ndarray  # (K,) packet size before compression
    encode_s: np.ndarray  # (K,) measured encode time
    packets_path: Path

    @property
    def n_frames(self) -> int:
        return int(self.timestamps_s.size)

    @property
    def n_keyframes(self) -> int:
        return int(self.raw_bytes.size)

    def packet(self, seq: int) -> bytes:
        start, end = int(self.packet_offsets[seq]), int(self.packet_offsets[seq + 1])
        with self.packets_path.open("rb") as fh:
            fh.seek(start)
            return fh.read(end - start)

    def frame_work(self, index: int) -> dict[str, float]:
        return {k: float(v[index]) for k, v in self.work.items()}


def sequence_identity(sequence_dir: Path) -> dict[str, object]:
    """What names a sequence: the frame cache key of rendered data, else a digest of its lists."""
    manifest = sequence_dir / "manifest.json"
    if manifest.is_file():
        try:
            return {"frames_key": json.loads(manifest.read_text())["key"]}
        except (ValueError, KeyError):
            pass
    lists = {role: file_sha256(path) for role, path in sequence_lists(sequence_dir).items()}
    return {"path": str(sequence_dir.resolve()), **lists}


def replay_key(sequence_dir: Path, config: FrontendConfig, agent_id: int) -> str:
    return cache_key(
        {
            "version": REPLAY_VERSION,
            "code": frontend_code_digest(),
            "sequence": sequence_identity(sequence_dir),
            "frontend": config.model_dump(mode="json"),
            "agent": agent_id,
        }
    )


def _build(sequence_dir: Path, config: FrontendConfig, agent_id: int, into: Path, max_frames: int | None) -> None:
    seq = open_sequence(sequence_dir)
    frontend = frontend_for_sequence(seq, config, agent_id)  # the sequence's camera, distortion and mount
    n = len(seq) if max_frames is None else min(len(seq), max_frames)
    arrays: dict[str, np.ndarray] = {
        "timestamps_s": np.empty(n),
        "poses": np.empty((n, 4, 4)),
        "tracked": np.zeros(n, bool),
        "segment": np.zeros(n, np.int64),
        "keyframe_index": np.full(n, -1, np.int64),
        "window_bytes": np.zeros(n, np.int64),
        "track_s": np.zeros(n),
    }
    work = {k: np.zeros(n, np.int64) for k in WORK_FIELDS}
    offsets, raws, encode_s = [0], [], []
    with (into / "packets.bin").open("wb") as packets:
        for i in range(n):
            frame = seq[i]
            t0 = time.perf_counter()
            res = track_frame(frontend, frame)
            arrays["track_s"][i] = time.perf_counter() - t0
            arrays["timestamps_s"][i] = frame.timestamp_s
            arrays["poses"][i] = res.pose_world_cam
            arrays["tracked"][i] = res.tracked
            arrays["segment"][i] = res.segment
            arrays["window_bytes"][i] = frontend.window_bytes()
            for k, v in res.work.as_dict().items():
                work[k][i] = v
            if res.keyframe is not None:
                t0 = time.perf_counter()
                data = encode_keyframe(res.keyframe, config.codec, config.level, config.depth_encoding)
                encode_s.append(time.perf_counter() - t0)
                raws.append(raw_size(res.keyframe, config.depth_encoding))
                arrays["keyframe_index"][i] = res.keyframe.seq
                packets.write(data)
                offsets.append(offsets[-1] + len(data))
    payload: dict[str, Any] = {
        **arrays,
        **{f"work_{k}": v for k, v in work.items()},
        "packet_offsets": np.array(offsets, np.int64),
        "raw_bytes": np.array(raws, np.int64),
        "encode_s": np.array(encode_s),
    }
    np.savez(into / "frames.npz", **payload)


def _load(entry: Path, sequence_dir: Path, agent_id: int) -> FrontendReplay:
    with np.load(entry / "frames.npz") as data:
        d = {k: data[k] for k in data.files}
    return FrontendReplay(
        agent_id=agent_id,
        sequence_dir=sequence_dir,
        timestamps_s=d["timestamps_s"],
        poses=d["poses"],
        tracked=d["tracked"],
        segment=d["segment"],
        keyframe_index=d["keyframe_index"],
        window_bytes=d["window_bytes"],
        work={k: d[f"work_{k}"] for k in WORK_FIELDS},
        track_s=d["track_s"],
        packet_offsets=d["packet_offsets"],
        raw_bytes=d["raw_bytes"],
        encode_s=d["encode_s"],
        packets_path=entry / "packets.bin",
    )


def frontend_replay(
    sequence_dir: Path, config: FrontendConfig, agent_id: int, max_frames: int | None = None
) -> FrontendReplay:
    """The cached frontend output for this sequence and settings, computed once."""
    sequence_dir = Path(sequence_dir)
    key = replay_key(sequence_dir, config, agent_id) + ("" if max_frames is None else f"-n{max_frames}")
    entry = cache_dir() / "frontend" / key
    entry.parent.mkdir(parents=True, exist_ok=True)
    # One builder per entry across processes (sweep workers): the others wait and reuse its result.
    with (entry.parent / f".{key}.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        return _load_or_build(entry, key, sequence_dir, config, agent_id, max_frames)


def _load_or_build(
    entry: Path, key: str, sequence_dir: Path, config: FrontendConfig, agent_id: int, max_frames: int | None
) -> FrontendReplay:
    if entry.exists() or entry.is_symlink():
        try:
            verify_entry(entry, key)
            return _load(entry, sequence_dir, agent_id)
        except CacheError as exc:
            log.warning("frontend replay cache entry rejected, rebuilding: %s", exc)
            discard(entry)  # a folder, or a file put in its place
    entry.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{key}.", dir=entry.parent))
    try:
        _build(sequence_dir, config, agent_id, staging, max_frames)
        write_manifest(staging, key, {"sequence": str(sequence_dir), "agent": agent_id})
        try:
            staging.rename(entry)
        except OSError:  # another process built it meanwhile: use theirs
            shutil.rmtree(staging, ignore_errors=True)
            verify_entry(entry, key)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return _load(entry, sequence_dir, agent_id)


def _build_one(args: tuple[Path, FrontendConfig, int]) -> None:
    frontend_replay(*args)


def frontend_replays(sequence_dirs: list[Path], config: FrontendConfig) -> list[FrontendReplay]:
    """One replay per agent; missing entries are built in parallel processes (one per core), except
    inside a daemonic worker (a sweep's pool or Dask), which builds them in turn."""
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    missing = [
        (Path(d), config, agent)
        for agent, d in enumerate(sequence_dirs)
        if not (cache_dir() / "frontend" / replay_key(Path(d), config, agent)).exists()
    ]
    workers = min(len(missing), os.cpu_count() or 1)
    if workers > 1 and not multiprocessing.current_process().daemon:
        try:
            with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
                list(pool.map(_build_one, missing))
        except BrokenProcessPool:  # e.g. a script without an `if __name__ == "__main__":` guard
            log.warning("parallel frontend replay failed; building the replays in this process")
    return [frontend_replay(Path(d), config, agent) for agent, d in enumerate(sequence_dirs)]
