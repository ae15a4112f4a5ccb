"""The frontend's result for each frame an edge takes: exactly what the real code gives for the frames
taken so far, replayed from the cache where a recorded run took the same frames, computed live where
none did.

The frontend is causal: its result for a frame depends only on the frames it processed before. So a
cached replay (the whole sequence, or a subset recorded by an earlier run that skipped frames) can
serve the next frame as long as its frames so far are the frames this run took and its next one is
this frame. When no replay can, the real frontend takes over: it first re-tracks the frames taken so
far (to reach the same state; the results are checked against the replay's), then tracks every
further frame live. A run that computed frames live records its subset of frames as a new entry, so
the same run again (same seed, same settings) is served from the cache.
"""

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from simulator.paths import cache_dir
from simulator.slam.frontend import Frontend
from simulator.slam.frontend_config import FrontendConfig
from simulator.system.replay_cache import (
    FRAME_INDEX_FILE,
    FrontendReplay,
    ReplayWriter,
    entry_lock,
    replay_key,
    single_threaded_opencv,
    subset_entries,
    subset_key,
    verified_replay,
)
from simulator.system.sequence_vo import frontend_for_sequence, track_frame
from simulator.world.sequences import Sequence, open_sequence

log = logging.getLogger(__name__)

POSE_TOLERANCE = 1e-9  # re-tracked frames must reproduce the replay's poses (same code, same frames)


@dataclass(frozen=True)
class TrackedFrame:
    """What the edge needs of one tracked frame."""

    index: int  # frame of the sequence
    timestamp_s: float
    pose: np.ndarray  # (4, 4) camera-to-world in the odometry frame
    tracked: bool
    segment: int
    keyframe_seq: int  # -1: no keyframe
    window_bytes: int
    work: dict[str, float]  # TrackingWork counts
    track_s: float  # measured CPU time of the tracking call
    packet: bytes | None  # the encoded keyframe
    raw_bytes: int
    encode_s: float  # measured CPU time of encoding it


def _frame_from_replay(replay: FrontendReplay, row: int) -> TrackedFrame:
    seq = int(replay.keyframe_index[row])
    return TrackedFrame(
        index=int(replay.frame_indices[row]),
        timestamp_s=float(replay.timestamps_s[row]),
        pose=replay.poses[row],
        tracked=bool(replay.tracked[row]),
        segment=int(replay.segment[row]),
        keyframe_seq=seq,
        window_bytes=int(replay.window_bytes[row]),
        work=replay.frame_work(row),
        track_s=float(replay.track_s[row]),
        packet=replay.packet(seq) if seq >= 0 else None,
        raw_bytes=int(replay.raw_bytes[seq]) if seq >= 0 else 0,
        encode_s=float(replay.encode_s[seq]) if seq >= 0 else 0.0,
    )


class FrameSource:
    """One agent's frontend over the frames its edge takes (`track(index)` in increasing order)."""

    def __init__(self, full: FrontendReplay, config: FrontendConfig) -> None:
        self.full = full
        self.config = config
        self.agent_id = full.agent_id
        self.sequence_dir = Path(full.sequence_dir)
        self.base_key = replay_key(self.sequence_dir, config)
        self.taken: list[int] = []
        self._serving = full  # the replay that served the frames taken so far (all of them)
        self._subsets: list[tuple[Path, np.ndarray]] | None = None  # (entry, its frames), read when needed
        self._frontend: Frontend | None = None
        self._sequence: Sequence | None = None
        self._writer: ReplayWriter | None = None
        self.frames_computed = 0  # frames tracked live by the real frontend in this run

    @property
    def live(self) -> bool:
        return self._frontend is not None

    def track(self, index: int) -> TrackedFrame:
        if self.taken and index <= self.taken[-1]:
            raise ValueError(f"frames must be taken in order: {index} after {self.taken[-1]}")
        row = len(self.taken)
        if self._frontend is None:
            replay = self._replay_serving(index, row)
            if replay is not None:
                self.taken.append(index)
                return _frame_from_replay(replay, row)
            self._go_live()
        self.taken.append(index)
        return self._track_live(index)

    def _matches(self, frames: np.ndarray, index: int, row: int) -> bool:
        return frames.size > row and int(frames[row]) == index and np.array_equal(frames[:row], self.taken)

    def _replay_serving(self, index: int, row: int) -> FrontendReplay | None:
        """A cached replay whose frames so far are ours and whose next frame is `index`."""
        if self._matches(self._serving.frame_indices, index, row):
            return self._serving
        if self._subsets is None:
            self._subsets = [(e, np.load(e / FRAME_INDEX_FILE)) for e in subset_entries(self.base_key)
                             if (e / FRAME_INDEX_FILE).is_file()]
        for entry, frames in self._subsets:
            if self._matches(frames, index, row):
                replay = verified_replay(entry, entry.name, self.sequence_dir, self.agent_id)
                if replay is not None:
                    self._serving = replay
                    return replay
        return None

    def _go_live(self) -> None:
        """Bring a real frontend to the state after the frames taken so far, then track live."""
        self._sequence = open_sequence(self.sequence_dir)
        self._frontend = frontend_for_sequence(self._sequence, self.config, self.agent_id)
        self._writer = ReplayWriter(cache_dir() / "frontend", self.base_key, self.config)
        source = self._serving
        log.info("agent %d: frontend live from frame %d (%d frames re-tracked)", self.agent_id,
                 self.taken[-1] + 1 if self.taken else 0, len(self.taken))
        with single_threaded_opencv():
            for row, index in enumerate(self.taken):
                frame = self._sequence[index]
                result = track_frame(self._frontend, frame)
                if not np.allclose(result.pose_world_cam, source.poses[row], atol=POSE_TOLERANCE, rtol=0):
                    log.warning("agent %d frame %d: re-tracked pose differs from the replay's", self.agent_id, index)
                self._writer.add_row(source, row)

    def _track_live(self, index: int) -> TrackedFrame:
        assert self._frontend is not None and self._sequence is not None and self._writer is not None
        frame = self._sequence[index]
        with single_threaded_opencv():
            t0 = time.thread_time()
            result = track_frame(self._frontend, frame)
            track_s = time.thread_time() - t0
            seq, packet = self._writer.add_result(index, result, self._frontend, track_s)
        self.frames_computed += 1
        raw = self._writer.raws[-1] if packet is not None else 0
        encode_s = self._writer.encode_s[-1] if packet is not None else 0.0
        return TrackedFrame(
            index=index,
            timestamp_s=float(frame.timestamp_s),
            pose=result.pose_world_cam,
            tracked=result.tracked,
            segment=result.segment,
            keyframe_seq=seq,
            window_bytes=self._frontend.window_bytes(),
            work={k: float(v) for k, v in result.work.as_dict().items()},
            track_s=track_s,
            packet=packet,
            raw_bytes=raw,
            encode_s=encode_s,
        )

    def finish(self) -> Path | None:
        """Record the frames computed live (with the ones before them) as a cache entry; its path."""
        if self._writer is None:
            return None
        writer, self._writer = self._writer, None
        key = subset_key(self.base_key, writer.frame_indices)
        with entry_lock(key):
            if (cache_dir() / "frontend" / key).exists():
                writer.abandon()
                return cache_dir() / "frontend" / key
            return writer.seal(key, {"sequence": str(self.sequence_dir), "agent": self.agent_id,
                                     "frames": len(self.taken), "of": self.full.n_frames})
