"""Run the edge frontend alone over a sequence (TUM RGB-D or EuRoC ASL stereo layout, real or rendered):
trajectory, keyframes, timing."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from simulator.camera import CameraIntrinsics
from simulator.slam.frontend import FrameResult, Frontend
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.keyframe import Keyframe
from simulator.slam.stereo import StereoKeypoints, StereoMatchConfig
from simulator.world.euroc import StereoFrame, StereoSequence
from simulator.world.sequences import Sequence, open_sequence
from simulator.world.tum import RgbdFrame, TumSequence, format_tum_line, write_tum_trajectory

log = logging.getLogger(__name__)


@dataclass
class FrameRecord:
    """Per-frame summary kept by `run_vo` (FrameResult without images)."""

    index: int
    timestamp_s: float
    tracked: bool
    is_keyframe: bool
    keyframe_reason: str
    relocalized: bool
    new_segment: bool
    segment: int
    n_features: int
    n_matches: int
    n_inliers: int
    inlier_ratio: float
    track_ms: float  # wall time of Frontend.track
    window_bytes: int


@dataclass
class VoResult:
    sequence_dir: Path
    timestamps_s: np.ndarray  # (N,) image timestamps
    poses: np.ndarray  # (N, 4, 4) camera-to-world estimates
    frames: list[FrameRecord]
    keyframes: list[Keyframe] = field(default_factory=list)  # empty unless keep_keyframes

    @property
    def track_ms(self) -> np.ndarray:
        return np.array([f.track_ms for f in self.frames])

    @property
    def n_lost(self) -> int:
        return sum(not f.tracked for f in self.frames)

    @property
    def keyframe_indices(self) -> list[int]:
        return [f.index for f in self.frames if f.is_keyframe]

    def summary(self) -> dict[str, float | int]:
        ms = self.track_ms
        return {
            "frames": len(self.frames),
            "keyframes": len(self.keyframe_indices),
            "lost_frames": self.n_lost,
            "segments": (self.frames[-1].segment + 1) if self.frames else 0,
            "median_ms_per_frame": float(np.median(ms)) if len(ms) else 0.0,
            "mean_ms_per_frame": float(np.mean(ms)) if len(ms) else 0.0,
        }

    def write(self, trajectory_path: str | Path) -> Path:
        """Write the TUM trajectory and a keyframe list `<stem>.keyframes.txt` beside it."""
        trajectory_path = Path(trajectory_path)
        trajectory_path.parent.mkdir(parents=True, exist_ok=True)
        write_tum_trajectory(trajectory_path, self.timestamps_s, self.poses)
        kf_path = trajectory_path.with_name(trajectory_path.stem + ".keyframes.txt")
        lines = ["# seq frame_index segment reason timestamp tx ty tz qx qy qz qw"]
        seq = 0
        for f in self.frames:
            if f.is_keyframe:
                pose_line = format_tum_line(f.timestamp_s, self.poses[f.index])
                lines.append(f"{seq} {f.index} {f.segment} {f.keyframe_reason} {pose_line}")
                seq += 1
        kf_path.write_text("\n".join(lines) + "\n")
        return kf_path


def frontend_for_sequence(
    seq: Sequence, config: FrontendConfig, agent_id: int = 0, initial_pose: np.ndarray | None = None,
    stereo_match: StereoMatchConfig | None = None,
) -> Frontend:
    """A Frontend with the sequence's camera (intrinsics, distortion, rolling shutter) and mount; for a stereo
    sequence, keypoint depths from its rectified pair (`stereo_match`) and the depth residuals weighted by its
    real baseline."""
    if initial_pose is None:
        initial_pose = seq.base_T_cam if seq.base_T_cam is not None else np.eye(4)
    if isinstance(seq, StereoSequence):
        config = config.model_copy(update={"depth_baseline_m": seq.camera.baseline_m})
        return Frontend(
            config, seq.intrinsics, agent_id=agent_id, initial_pose=initial_pose,
            keypoint_depth=StereoKeypoints(config, seq.camera, stereo_match or StereoMatchConfig()),
        )
    return Frontend(
        config, seq.intrinsics, agent_id=agent_id, initial_pose=initial_pose, distortion=seq.distortion,
        rolling_shutter_readout_s=seq.rolling_shutter_readout_s,
    )


def track_frame(frontend: Frontend, frame: RgbdFrame | StereoFrame) -> FrameResult:
    """One frame of either layout through the frontend."""
    if isinstance(frame, StereoFrame):
        return frontend.track(frame.rgb, None, frame.timestamp_s, right=frame.right)
    return frontend.track(frame.rgb, frame.depth_m, frame.timestamp_s)


def run_vo(
    sequence_dir: str | Path,
    config: FrontendConfig | None = None,
    *,
    intrinsics: CameraIntrinsics | None = None,
    initial_pose: np.ndarray | None = None,
    max_frames: int | None = None,
    keep_keyframes: bool = False,
    agent_id: int = 0,
    frame_indices: list[int] | None = None,
    stereo_match: StereoMatchConfig | None = None,
) -> VoResult:
    """Track the associated frames of a sequence: all of them, the first `max_frames`, or exactly
    `frame_indices` (in that order; e.g. every other frame for 15 Hz input, or the frames a real-time edge
    processed). `initial_pose` defaults to the sequence's `base_T_cam` (camera.yaml of rendered data) or the
    identity. Timing covers `Frontend.track` only (not PNG reading). `FrameRecord.index` is the position in
    the tracked list."""
    config = config or FrontendConfig()
    seq = open_sequence(sequence_dir) if intrinsics is None else TumSequence(sequence_dir, intrinsics=intrinsics)
    frontend = frontend_for_sequence(seq, config, agent_id=agent_id, initial_pose=initial_pose,
                                     stereo_match=stereo_match)
    if frame_indices is None:
        frame_indices = list(range(len(seq) if max_frames is None else min(max_frames, len(seq))))
    n = len(frame_indices)
    stamps = np.empty(n)
    poses = np.empty((n, 4, 4))
    records: list[FrameRecord] = []
    keyframes: list[Keyframe] = []
    for i, source_index in enumerate(frame_indices):
        frame = seq[source_index]
        t0 = time.perf_counter()
        res: FrameResult = track_frame(frontend, frame)
        ms = (time.perf_counter() - t0) * 1e3
        stamps[i] = frame.timestamp_s
        poses[i] = res.pose_world_cam
        records.append(
            FrameRecord(
                index=i, timestamp_s=frame.timestamp_s, tracked=res.tracked, is_keyframe=res.is_keyframe,
                keyframe_reason=res.keyframe_reason.value, relocalized=res.relocalized,
                new_segment=res.new_segment, segment=res.segment, n_features=res.n_features,
                n_matches=res.n_matches, n_inliers=res.n_inliers, inlier_ratio=res.inlier_ratio,
                track_ms=ms, window_bytes=frontend.window_bytes(),
            )
        )
        if keep_keyframes and res.keyframe is not None:
            keyframes.append(res.keyframe)
    result = VoResult(Path(sequence_dir), stamps, poses, records, keyframes)
    log.info("vo %s: %s", seq.name, result.summary())
    return result
