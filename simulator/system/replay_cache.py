"""Replay cache of the edge frontend's output, per (sequence, frontend settings, frames processed).

The downlink carries only ACKs, so what the frontend produces does not depend on the network: the
paper records once and replays the same input for every condition, and so do we. But it does depend
on which frames the frontend got: an edge slower than its camera skips frames, and the frontend's
output on the frames it took differs. So an entry holds the results of one set of frames: the whole
sequence (the entry every run without a skipped frame uses, unchanged), or a subset recorded when a
run skipped frames (`frame_source` serves and records them). An entry holds per-frame results (pose,
tracking state, operation counts, window bytes, measured CPU time) and the encoded keyframe packets;
it is content-addressed, staged and sealed by the same manifest as the frame cache, verified before
use, and rebuilt if anything is missing or altered. The frontend's output does not depend on which
agent runs it except for the agent id its keyframes carry, so one entry serves every agent on that
sequence (an agent replaying another robot's recording): packets are handed out under the reading
agent's id (`packet.with_agent_id`).
"""

import fcntl
import hashlib
import json
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from simulator.errors import CacheError
from simulator.paths import cache_dir
from simulator.slam.frontend import FrameResult, Frontend, TrackingWork
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.packet import encode_keyframe, raw_size, with_agent_id
from simulator.system.sequence_vo import frontend_for_sequence, track_frame
from simulator.world.cache import cache_key, discard, file_sha256, remove_stale, verify_entry, write_manifest
from simulator.world.sequences import open_sequence, sequence_lists

log = logging.getLogger(__name__)

REPLAY_VERSION = 2  # 2: CPU time per frame (thread, OpenCV on one thread), frame indices of a subset
WORK_FIELDS = tuple(f.name for f in fields(TrackingWork))
FRAME_INDEX_FILE = "frame_indices.npy"  # beside frames.npz, read alone when looking for a subset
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
    "../system/sequence_vo.py",  # the frontend a sequence gets (camera, distortion, mount)
    "../world/tum.py",  # the camera defaults of real sequences
    "../world/euroc.py",  # stereo calibration and rectification
)


def frontend_code_digest() -> str:
    slam_dir = Path(__file__).resolve().parent.parent / "slam"
    digest = hashlib.sha256()
    extra = sorted(p.name for p in slam_dir.glob("frontend*.py") if p.name not in FRONTEND_SOURCES)
    for name in (*FRONTEND_SOURCES, *extra):
        path = slam_dir / name
        digest.update(name.encode())
        digest.update(path.read_bytes() if path.is_file() else b"missing")
    return digest.hexdigest()[:16]


@contextmanager
def single_threaded_opencv() -> Iterator[None]:
    """OpenCV on the calling thread only: its CPU time then holds all the work, and a frame's result
    never depends on how many threads OpenCV had (the replayed and the live frontend run alike)."""
    previous = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(previous)


@dataclass
class FrontendReplay:
    """Everything the edge produced for one set of frames of one sequence, frame by frame."""

    agent_id: int
    sequence_dir: Path
    frame_indices: np.ndarray  # (N,) the sequence frames processed, in order (all of them: 0..N-1)
    timestamps_s: np.ndarray  # (N,) image timestamps
    poses: np.ndarray  # (N, 4, 4) the edge's camera-to-world estimates
    tracked: np.ndarray  # (N,) bool
    segment: np.ndarray  # (N,) int
    keyframe_index: np.ndarray  # (N,) int: keyframe seq made at this frame, -1 if none
    window_bytes: np.ndarray  # (N,) bytes held by the sliding window after the frame
    work: dict[str, np.ndarray]  # TrackingWork counts per frame
    track_s: np.ndarray  # (N,) measured CPU time of Frontend.track
    packet_offsets: np.ndarray  # (K + 1,) offsets into packets.bin
    raw_bytes: np.ndarray  # (K,) packet size before compression
    encode_s: np.ndarray  # (K,) measured encode CPU time
    packets_path: Path

    @property
    def n_frames(self) -> int:
        return int(self.timestamps_s.size)

    @property
    def n_keyframes(self) -> int:
        return int(self.raw_bytes.size)

    def packet(self, seq: int) -> bytes:
        """Keyframe `seq`'s packet, as this replay's agent sends it."""
        start, end = int(self.packet_offsets[seq]), int(self.packet_offsets[seq + 1])
        with self.packets_path.open("rb") as fh:
            fh.seek(start)
            return with_agent_id(fh.read(end - start), self.agent_id)

    def frame_work(self, row: int) -> dict[str, float]:
        return {k: float(v[row]) for k, v in self.work.items()}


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


def replay_key(sequence_dir: Path, config: FrontendConfig) -> str:
    """The key of the whole-sequence entry; a subset's key adds the digest of its frame indices."""
    return cache_key(
        {
            "version": REPLAY_VERSION,
            "code": frontend_code_digest(),
            "sequence": sequence_identity(sequence_dir),
            "frontend": config.model_dump(mode="json"),
        }
    )


def subset_key(base_key: str, frame_indices: np.ndarray) -> str:
    digest = hashlib.sha256(np.ascontiguousarray(frame_indices, dtype=np.int64).tobytes()).hexdigest()[:16]
    return f"{base_key}-f{digest}"


def subset_entries(base_key: str) -> list[Path]:
    """The subset entries recorded for a whole-sequence key, in a stable order."""
    return sorted((cache_dir() / "frontend").glob(f"{base_key}-f*"))


class ReplayWriter:
    """Collects a replay frame by frame (results and packets) into a staging folder, then seals it."""

    def __init__(self, root: Path, key: str, config: FrontendConfig) -> None:
        """`key`: the whole-sequence key (a subset's own key is known only at `seal`)."""
        root.mkdir(parents=True, exist_ok=True)
        self.root, self.config = root, config
        self.staging = Path(tempfile.mkdtemp(prefix=f".staging-{key.replace('-', '_')}-{os.getpid()}-", dir=root))
        self._packets = (self.staging / "packets.bin").open("wb")
        self.rows: dict[str, list[Any]] = {k: [] for k in (
            "frame_indices", "timestamps_s", "poses", "tracked", "segment", "keyframe_index", "window_bytes", "track_s"
        )}
        self.work: dict[str, list[int]] = {k: [] for k in WORK_FIELDS}
        self.offsets, self.raws, self.encode_s = [0], [], []  # type: ignore[var-annotated]

    def add_row(self, replay: FrontendReplay, row: int) -> None:
        """Copy one frame (and its keyframe packet) from another replay."""
        seq = int(replay.keyframe_index[row])
        packet = replay.packet(seq) if seq >= 0 else None
        self._add(
            int(replay.frame_indices[row]), float(replay.timestamps_s[row]), replay.poses[row],
            bool(replay.tracked[row]), int(replay.segment[row]), seq, int(replay.window_bytes[row]),
            float(replay.track_s[row]), {k: int(v[row]) for k, v in replay.work.items()},
            None if packet is None else (packet, int(replay.raw_bytes[seq]), float(replay.encode_s[seq])),
        )

    def add_result(
        self, index: int, result: FrameResult, frontend: Frontend, track_s: float
    ) -> tuple[int, bytes | None]:
        """Record a frame the frontend just tracked (encoding its keyframe); returns (seq, packet)."""
        packet = None
        seq = -1
        if result.keyframe is not None:
            cfg = self.config
            t0 = time.thread_time()
            data = encode_keyframe(result.keyframe, cfg.codec, cfg.level, cfg.depth_encoding)
            packet = (data, raw_size(result.keyframe, cfg.depth_encoding), time.thread_time() - t0)
            seq = result.keyframe.seq
        self._add(
            index, result.timestamp_s, result.pose_world_cam, result.tracked, result.segment, seq,
            frontend.window_bytes(), track_s, result.work.as_dict(), packet,
        )
        return seq, None if packet is None else packet[0]

    def _add(
        self, index: int, t_s: float, pose: np.ndarray, tracked: bool, segment: int, seq: int, window: int,
        track_s: float, work: dict[str, int], packet: tuple[bytes, int, float] | None,
    ) -> None:
        for name, value in (
            ("frame_indices", index), ("timestamps_s", t_s), ("poses", pose), ("tracked", tracked),
            ("segment", segment), ("keyframe_index", seq), ("window_bytes", window), ("track_s", track_s),
        ):
            self.rows[name].append(value)
        for k in WORK_FIELDS:
            self.work[k].append(int(work.get(k, 0)))
        if packet is not None:
            data, raw, encode_s = packet
            self._packets.write(data)
            self.offsets.append(self.offsets[-1] + len(data))
            self.raws.append(raw)
            self.encode_s.append(encode_s)

    @property
    def frame_indices(self) -> np.ndarray:
        return np.array(self.rows["frame_indices"], np.int64)

    def seal(self, key: str, meta: dict[str, Any]) -> Path:
        """Write the arrays and the manifest and move the entry into place as `key` (another process's
        copy of the same key, if it got there first, is as good)."""
        self._packets.close()
        n = len(self.rows["frame_indices"])
        arrays: dict[str, Any] = {
            "frame_indices": np.array(self.rows["frame_indices"], np.int64),
            "timestamps_s": np.array(self.rows["timestamps_s"], np.float64),
            "poses": np.array(self.rows["poses"], np.float64).reshape(n, 4, 4),
            "tracked": np.array(self.rows["tracked"], bool),
            "segment": np.array(self.rows["segment"], np.int64),
            "keyframe_index": np.array(self.rows["keyframe_index"], np.int64),
            "window_bytes": np.array(self.rows["window_bytes"], np.int64),
            "track_s": np.array(self.rows["track_s"], np.float64),
            **{f"work_{k}": np.array(v, np.int64) for k, v in self.work.items()},
            "packet_offsets": np.array(self.offsets, np.int64),
            "raw_bytes": np.array(self.raws, np.int64),
            "encode_s": np.array(self.encode_s, np.float64),
        }
        np.savez(self.staging / "frames.npz", **arrays)
        np.save(self.staging / FRAME_INDEX_FILE, arrays["frame_indices"])
        write_manifest(self.staging, key, meta)
        entry = self.root / key
        try:
            self.staging.rename(entry)
        except OSError:  # another process built it meanwhile: use theirs
            shutil.rmtree(self.staging, ignore_errors=True)
            verify_entry(entry, key)
        return entry

    def abandon(self) -> None:
        self._packets.close()
        shutil.rmtree(self.staging, ignore_errors=True)


def _build(sequence_dir: Path, config: FrontendConfig, agent_id: int, key: str, max_frames: int | None) -> Path:
    remove_stale(cache_dir() / "frontend")  # staging folders of builders that were killed
    seq = open_sequence(sequence_dir)
    frontend = frontend_for_sequence(seq, config, agent_id)  # the sequence's camera, distortion and mount
    n = len(seq) if max_frames is None else min(len(seq), max_frames)
    writer = ReplayWriter(cache_dir() / "frontend", key, config)
    try:
        with single_threaded_opencv():
            for i in range(n):
                frame = seq[i]
                t0 = time.thread_time()
                res = track_frame(frontend, frame)
                writer.add_result(i, res, frontend, time.thread_time() - t0)
        return writer.seal(key, {"sequence": str(sequence_dir), "agent": agent_id})
    except BaseException:
        writer.abandon()
        raise


def load_replay(entry: Path, sequence_dir: Path, agent_id: int) -> FrontendReplay:
    with np.load(entry / "frames.npz") as data:
        d = {k: data[k] for k in data.files}
    return FrontendReplay(
        agent_id=agent_id,
        sequence_dir=sequence_dir,
        frame_indices=d["frame_indices"],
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


@contextmanager
def entry_lock(key: str) -> Iterator[None]:
    """One builder per entry across processes (sweep workers): the others wait and reuse its result."""
    root = cache_dir() / "frontend"
    root.mkdir(parents=True, exist_ok=True)
    with (root / f".{key}.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def verified_replay(entry: Path, key: str, sequence_dir: Path, agent_id: int) -> FrontendReplay | None:
    """The entry if it verifies, else None (and the entry removed)."""
    if not (entry.exists() or entry.is_symlink()):
        return None
    try:
        verify_entry(entry, key)
        return load_replay(entry, sequence_dir, agent_id)
    except CacheError as exc:
        log.warning("frontend replay cache entry rejected, rebuilding: %s", exc)
        discard(entry)  # a folder, or a file put in its place
        return None


def frontend_replay(
    sequence_dir: Path, config: FrontendConfig, agent_id: int, max_frames: int | None = None
) -> FrontendReplay:
    """The cached frontend output for every frame of this sequence and settings, computed once."""
    sequence_dir = Path(sequence_dir)
    key = replay_key(sequence_dir, config) + ("" if max_frames is None else f"-n{max_frames}")
    entry = cache_dir() / "frontend" / key
    with entry_lock(key):
        replay = verified_replay(entry, key, sequence_dir, agent_id)
        if replay is not None:
            return replay
        return load_replay(_build(sequence_dir, config, agent_id, key, max_frames), sequence_dir, agent_id)


def _build_one(args: tuple[Path, FrontendConfig, int]) -> None:
    frontend_replay(*args)


def frontend_replays(sequence_dirs: list[Path], config: FrontendConfig) -> list[FrontendReplay]:
    """One replay per agent; missing entries are built in parallel processes (one per core), except
    inside a daemonic worker (a sweep's pool or Dask), which builds them in turn."""
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    missing: dict[str, tuple[Path, FrontendConfig, int]] = {}
    for agent, d in enumerate(sequence_dirs):
        key = replay_key(Path(d), config)
        if not (cache_dir() / "frontend" / key).exists():
            missing.setdefault(key, (Path(d), config, agent))  # agents on one sequence share its entry
    workers = min(len(missing), os.cpu_count() or 1)
    if workers > 1 and not multiprocessing.current_process().daemon:
        try:
            with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
                list(pool.map(_build_one, missing.values()))
        except BrokenProcessPool:  # e.g. a script without an `if __name__ == "__main__":` guard
            log.warning("parallel frontend replay failed; building the replays in this process")
    return [frontend_replay(Path(d), config, agent) for agent, d in enumerate(sequence_dirs)]
