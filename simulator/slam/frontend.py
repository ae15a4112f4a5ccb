"""The edge frontend: ORB RGB-D visual odometry against a sliding-window local map, keyframe selection.

Per frame (`Frontend.track`):

1. Grid-bucketed ORB features; the depth image gives each feature a measured depth (0 = none, and 0
   on depth discontinuities, `measurements.DepthSampler`). When most of the image's corners lie where
   the depth image has no reading (a corridor's far end beyond the sensor's range), detection is
   restricted to pixels with depth (`features.OrbExtractor`), since only those can become map points.
2. Constant-velocity prediction of the pose; the local map's points (last W keyframes, world frame) are
   projected with it and matched to features within `match_radius_px` (guided matching). Too few matches
   fall back to brute-force matching against the whole window.
3. PnP RANSAC (OpenCV EPnP, seeded RNG) from the predicted pose, then robust motion-only Gauss-Newton
   over all matches with reprojection and depth residuals (`simulator.slam.pose`). A second guided search
   around the RANSAC pose re-collects the matches first on every frame with `second_pass_radius_px` > 0
   (~4 ms a frame), and otherwise only where the matches were few (below).
4. Tracking is lost when fewer than `min_inliers` survive or the pose jumps more than
   `max_frame_translation_m`. Then relocalization is tried (brute force against the window, RANSAC from
   scratch), on this frame and on the next ones; the pose is held meanwhile (`tracked` False). A frame
   that is recovered is flagged `relocalized`. After `max_lost_frames` lost frames that had enough
   features, a new segment starts: the local map is cleared, the pose stays at the last estimate (no
   silent jump) and the frame becomes the first keyframe of the new segment, flagged `new_segment` and
   carrying the new `segment` id, so the backend knows there is no odometry link between segments.
5. Keyframe rule of the paper (`keyframe_selection`): translation > Δd_th, rotation > Δθ_th, or inlier
   ratio < τ_track. The inlier ratio is n_inliers / n_features: the fraction of this frame's features
   explained by the local map, which falls as the view leaves the window's keyframes.
6. A keyframe takes over the map points its inliers matched (coordinates unchanged) and creates new
   points from its depth for its other features (`local_map`), so points in view do not drift.
7. With `local_ba` on, the keyframe's poses and points of the window are then adjusted together
   (`window_ba`, ORB-SLAM's local bundle adjustment over the window, oldest keyframe fixed); the keyframe
   and the frame report the adjusted pose, and tracking goes on against the adjusted points.

With `distortion` given (real TUM data), keypoints are undistorted right after extraction (depth is read
at the original pixel, where it is registered), and with `rolling_shutter_readout_s` > 0 (a property of
the camera, from its spec: `simulator.camera`) they are moved to a global shutter at the middle row
(`measurements.rolling_shutter_correct`, rotation and, where the depth is known, translation): first with
the constant-velocity motion for matching, then again with the motion from the last frame to the RANSAC
and to the refined pose, since the prediction lags when the rotation speed changes. So map points, PnP and
the keypoints a keyframe carries all follow the pinhole `intrinsics`. Rendered data needs neither.

When a frame's matches are few (brute force was needed, or fewer RANSAC inliers than τ_track of the
features: the prediction missed the motion, as after skipped frames), the matches are collected again
around the RANSAC pose before the refinement, so the frame is not tracked (and perhaps made a keyframe)
on a handful of matches.
Nothing here reads ground truth; the odometry frame is `initial_pose` at the first frame.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from simulator.camera import CameraIntrinsics
from simulator.slam.features import Features, OrbExtractor, to_gray
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.keyframe import Keyframe
from simulator.slam.keyframe_selection import KeyframeReason, KeyframeRule
from simulator.slam.keypoint_depth import DepthImageKeypoints, FrameDepth, KeypointDepth, SensorImages
from simulator.slam.local_map import LocalMap, Observations, WindowKeyframe
from simulator.slam.matching import Matches, brute_force_match, guided_match
from simulator.slam.measurements import (
    DepthSampler,
    motion_over,
    motion_rate,
    rolling_shutter_correct,
    smooth_rate,
    undistort,
)
from simulator.slam.pose import pnp_ransac, refine_pose
from simulator.slam.window_ba import adjust_window

log = logging.getLogger(__name__)


@dataclass
class TrackingWork:
    """Operation counts of one `track` call, for the compute-time cost model."""

    features_extracted: int = 0
    map_points_projected: int = 0
    descriptors_compared: int = 0  # guided-search Hamming distances
    bruteforce_pairs: int = 0  # brute-force Hamming distances
    ransac_iterations: int = 0
    pnp_points: int = 0
    refine_iterations: int = 0  # Gauss-Newton iterations over all refinement rounds
    map_points_created: int = 0
    ba_observations: int = 0  # local bundle adjustment at a keyframe (slam/window_ba.py): factors
    ba_points: int = 0
    ba_iterations: int = 0  # Levenberg-Marquardt iterations
    depth_masked_detections: int = 0  # 1 if ORB ran inside the valid-depth mask (features.OrbExtractor)
    stereo_features_extracted: int = 0  # ORB features of the right image (stereo)
    stereo_pairs_compared: int = 0  # epipolar-candidate Hamming distances (stereo)
    stereo_sad_windows: int = 0  # SAD windows of the sub-pixel search (stereo)
    dense_disparity_cells: int = 0  # pixels x disparities of a keyframe's dense depth (stereo)

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


@dataclass
class FrameResult:
    index: int
    timestamp_s: float
    pose_world_cam: np.ndarray  # (4, 4) camera-to-world in the odometry frame
    tracked: bool
    inlier_ratio: float  # n_inliers / n_features
    n_features: int
    n_matches: int
    n_inliers: int
    is_keyframe: bool
    keyframe: Keyframe | None
    keyframe_reason: KeyframeReason
    relocalized: bool
    new_segment: bool
    segment: int
    used_bruteforce: bool
    work: TrackingWork


@dataclass
class _Estimate:
    T_wc: np.ndarray
    n_matches: int
    n_inliers: int
    used_bruteforce: bool
    inlier_feature_idx: np.ndarray  # features explained by the local map ...
    inlier_map_idx: np.ndarray  # ... and the map points (indices into LocalMap.arrays()) they match


@dataclass
class _PendingCorrection:
    """New points of a keyframe made before its motion was known, awaiting their rolling-shutter correction."""

    seq: int
    first_point: int  # position of the first new point in the keyframe's window entry
    uv_rolling: np.ndarray  # (M, 2) undistorted keypoints as read out
    z_m: np.ndarray  # (M,) their depths
    pose_world_cam: np.ndarray


class Frontend:
    """Edge visual odometry of one agent. Not thread-safe; one instance per agent."""

    def __init__(
        self,
        config: FrontendConfig,
        intrinsics: CameraIntrinsics,
        agent_id: int = 0,
        initial_pose: np.ndarray | None = None,
        distortion: np.ndarray | None = None,
        rolling_shutter_readout_s: float = 0.0,
        keypoint_depth: KeypointDepth | None = None,
    ) -> None:
        self.config = config
        # OpenCV (k1, k2, p1, p2, k3) of the RGB camera, or None for an ideal pinhole (rendered data)
        self.distortion = None if distortion is None else np.asarray(distortion, dtype=np.float64).reshape(-1)
        if rolling_shutter_readout_s < 0:
            raise ValueError(f"rolling_shutter_readout_s must be >= 0, got {rolling_shutter_readout_s}")
        self.rolling_shutter_readout_s = float(rolling_shutter_readout_s)  # first-to-last row time [s], 0 = global
        self.intrinsics = intrinsics
        self.agent_id = agent_id
        self._K = intrinsics.matrix
        self._extractor = OrbExtractor(config)
        self._rule = KeyframeRule(config.kf_translation_m, config.kf_rotation_deg, config.tau_track)
        self.local_map = LocalMap(config.window_keyframes)
        pose = np.eye(4) if initial_pose is None else np.asarray(initial_pose, dtype=np.float64)
        if pose.shape != (4, 4):
            raise ValueError(f"initial_pose must be 4x4, got shape {pose.shape}")
        self._pose = pose.copy()
        self._velocity: np.ndarray | None = None  # T_prev_cur of the last two tracked frames ...
        self._velocity_dt = 0.0  # ... and the time between them [s]
        self._rate: np.ndarray | None = None  # smoothed motion rate (measurements.smooth_rate) [rad/s, m/s]
        self._last_timestamp_s: float | None = None
        self._timestamp_s = 0.0  # of the frame being tracked
        self._z = np.zeros(0)  # depth of this frame's keypoints [m], 0 = none
        self._last_kf_pose = pose.copy()
        self._next_seq = 0
        self._next_point_id = 0  # ids of the window's map points (local bundle adjustment)
        self._segment = 0
        self._frame_index = 0
        self._ever_started = False
        self._lost_frames = 0  # consecutive frames neither tracked nor relocalized
        self._uv_rolling = np.zeros((0, 2), np.float32)  # this frame's undistorted keypoints before correction
        self._rs_corrected = False  # this frame's keypoints were corrected with a motion estimate
        self._pending_rs: _PendingCorrection | None = None  # a keyframe made before its motion was known
        # where keypoints get their depth: the depth image (RGB-D, default) or a stereo match (slam.stereo)
        self._keypoint_depth = keypoint_depth or DepthImageKeypoints(DepthSampler(
            config.min_depth_m, config.max_depth_m, config.depth_patch_radius_px, config.depth_patch_max_inv_residual
        ))

    # ------------------------------------------------------------------ public API
    @property
    def pose_world_cam(self) -> np.ndarray:
        return self._pose.copy()

    @property
    def segment(self) -> int:
        return self._segment

    @property
    def keyframes_made(self) -> int:
        return self._next_seq

    def window_bytes(self) -> int:
        """Bytes held by the sliding window (W · m_win of eq. 1): map points, descriptors, poses."""
        return self.local_map.nbytes

    def track(
        self, rgb: np.ndarray, depth_m: np.ndarray | None, timestamp_s: float, right: np.ndarray | None = None
    ) -> FrameResult:
        """One frame: colour or grey image with its registered depth (RGB-D), or the rectified left image with
        `depth_m` None and the `right` image (stereo, with a stereo `keypoint_depth`)."""
        cfg = self.config
        work = TrackingWork()
        self._timestamp_s = float(timestamp_s)
        gray = to_gray(rgb)
        feats = self._extractor.extract(gray, depth_m)
        work.features_extracted = len(feats)
        work.depth_masked_detections = int(self._extractor.last_used_depth_mask)
        # depth is registered to the (distorted) RGB pixels; a stereo pair is rectified
        measured = self._keypoint_depth.measure(feats, SensorImages(gray, depth_m, right), work)
        z = measured.keypoint_depth_m
        self._z = z
        if self.distortion is not None:
            feats.uv = undistort(feats.uv, self._K, self.distortion)
        self._rs_corrected = False
        if self.rolling_shutter_readout_s > 0 and len(feats):
            self._uv_rolling = feats.uv.copy()  # undistorted, as read out row by row
            if self._velocity is not None and self._velocity_dt > 0:  # for matching: the predicted motion
                feats.uv = self._rolling_shutter(self._velocity, self._velocity_dt)
                self._rs_corrected = True
        index = self._frame_index
        self._frame_index += 1

        est: _Estimate | None = None
        relocalized = new_segment = False
        if len(self.local_map) > 0:
            if self._lost_frames == 0:
                est = self._track_window(feats, z, timestamp_s, work)
            if est is None:
                est = self._relocalize(feats, z, work)
                relocalized = est is not None
            elif self._lost_frames > 0:
                relocalized = True
            if relocalized:
                log.info("frame %d (t=%.3f): relocalized against the window", index, timestamp_s)

        reason = KeyframeReason.NONE
        can_start = int((z > 0).sum()) >= cfg.min_inliers
        if est is not None:
            tracked = True
            self._lost_frames = 0
            dt = timestamp_s - self._last_timestamp_s if self._last_timestamp_s is not None else 0.0
            self._velocity = np.linalg.inv(self._pose) @ est.T_wc if dt > 0 and not relocalized else None
            self._velocity_dt = dt
            self._rate = None if self._velocity is None else self._smoothed_rate(self._velocity, dt)
            self._pending_rs = None  # corrected with this frame's motion (`_correct_at`), or given up
            self._pose = est.T_wc
            inlier_ratio = est.n_inliers / max(1, len(feats))
            reason = self._rule.decide(self._last_kf_pose, self._pose, inlier_ratio)
        elif len(self.local_map) == 0 or (can_start and self._lost_frames >= cfg.max_lost_frames):
            # (re)start: the very first frame defines the odometry frame; after a loss the pose is held
            tracked = can_start and not self._ever_started
            inlier_ratio = 1.0 if tracked else 0.0
            self._velocity = self._rate = None
            self._pending_rs = None
            if len(self.local_map) > 0:
                self.local_map.clear()
                self._segment += 1
                log.warning("frame %d (t=%.3f): tracking lost, starting segment %d", index, timestamp_s, self._segment)
            if can_start:
                reason = KeyframeReason.FIRST
                new_segment = self._ever_started
                self._ever_started = True
                self._lost_frames = 0
        else:
            # lost: hold the pose, keep the window and try to relocalize on the next frames
            tracked = False
            inlier_ratio = 0.0
            self._velocity = self._rate = None
            self._pending_rs = None
            self._lost_frames += 1
            log.info("frame %d (t=%.3f): tracking lost (%d frame(s))", index, timestamp_s, self._lost_frames)

        self._last_timestamp_s = float(timestamp_s)
        keyframe = None
        if reason is not KeyframeReason.NONE:
            keyframe = self._make_keyframe(rgb, measured, timestamp_s, feats, z, est, work)
        return FrameResult(
            index=index,
            timestamp_s=float(timestamp_s),
            pose_world_cam=self._pose.copy(),
            tracked=tracked,
            inlier_ratio=float(inlier_ratio),
            n_features=len(feats),
            n_matches=est.n_matches if est else 0,
            n_inliers=est.n_inliers if est else 0,
            is_keyframe=keyframe is not None,
            keyframe=keyframe,
            keyframe_reason=reason,
            relocalized=relocalized,
            new_segment=new_segment,
            segment=self._segment,
            used_bruteforce=est.used_bruteforce if est else False,
            work=work,
        )

    # ------------------------------------------------------------------ internals
    def _project_window(self, T_cw: np.ndarray, points_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Xc = points_w @ T_cw[:3, :3].T + T_cw[:3, 3]
        idx = np.flatnonzero(Xc[:, 2] > self.config.min_depth_m)
        uv = self.intrinsics.project(np.take(Xc, idx, axis=0))  # np.take: row fancy-indexing is slower
        margin = 2.0
        inside = np.flatnonzero(
            (uv[:, 0] >= -margin)
            & (uv[:, 0] < self.intrinsics.width + margin)
            & (uv[:, 1] >= -margin)
            & (uv[:, 1] < self.intrinsics.height + margin)
        )
        return np.take(uv, inside, axis=0), np.take(idx, inside)

    def _guided(self, T_cw: np.ndarray, feats: Features, radius: float, work: TrackingWork) -> Matches:
        cfg = self.config
        points, desc, _ = self.local_map.arrays()
        proj, idx = self._project_window(T_cw, points)
        work.map_points_projected += len(idx)
        m = guided_match(proj, idx, desc, feats.uv, feats.descriptors, radius, cfg.match_max_hamming, cfg.match_ratio)
        work.descriptors_compared += m.pairs_compared
        return m

    def _bruteforce(self, feats: Features, work: TrackingWork) -> Matches:
        _, desc, _ = self.local_map.arrays()
        m = brute_force_match(feats.descriptors, desc, self.config.match_max_hamming, self.config.bf_ratio)
        work.bruteforce_pairs += m.pairs_compared
        return m

    def _ransac(
        self, feats: Features, matches: Matches, guess_T_cw: np.ndarray | None, iterations: int, work: TrackingWork
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """PnP RANSAC; returns (T_cw, inlier mask over matches) or None."""
        cfg = self.config
        points, _, _ = self.local_map.arrays()
        work.pnp_points += len(matches)
        ransac = pnp_ransac(
            points[matches.map_idx], feats.uv[matches.feature_idx].astype(np.float64), self._K, guess_T_cw,
            iterations, cfg.ransac_reprojection_px, cfg.ransac_confidence, cfg.rng_seed + self._frame_index,
        )
        work.ransac_iterations += ransac.iterations
        if not ransac.ok or len(ransac.inliers) < cfg.min_inliers // 2:
            return None
        mask = np.zeros(len(matches), bool)
        mask[ransac.inliers] = True
        return ransac.T_cw, mask

    def _refine(
        self, feats: Features, z: np.ndarray, matches: Matches, T_cw: np.ndarray, init: np.ndarray, work: TrackingWork
    ) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.config
        points, _, _ = self.local_map.arrays()
        f = matches.feature_idx
        ref = refine_pose(
            T_cw, points[matches.map_idx], feats.uv[f].astype(np.float64), self._extractor.scale_sigma[feats.octave[f]],
            z[f], self._K, cfg.depth_baseline_m, init, cfg.refine_rounds, cfg.refine_iterations,
        )
        work.refine_iterations += ref.iterations
        return ref.T_cw, ref.inlier_mask

    def _estimate(
        self, feats: Features, z: np.ndarray, matches: Matches, guess_T_cw: np.ndarray | None, iterations: int,
        used_bf: bool, work: TrackingWork,
    ) -> _Estimate | None:
        """RANSAC on `matches`, optionally a second guided search at the RANSAC pose, robust refinement."""
        cfg = self.config
        found = self._ransac(feats, matches, guess_T_cw, iterations, work)
        if found is None:
            return None
        T_cw, mask = found
        self._correct_at(T_cw, feats)
        radius = cfg.second_pass_radius_px
        if radius <= 0 and (used_bf or mask.sum() < cfg.tau_track * len(feats)):
            # few matches (brute force, or a prediction that missed the motion): the frame would become a
            # keyframe for its low inlier ratio; first collect the matches around the RANSAC pose
            radius = cfg.match_radius_px
        again = self._guided(T_cw, feats, radius, work) if radius > 0 else Matches.empty()
        if len(again) >= max(cfg.min_inliers, int(mask.sum())):
            T_ref, mask_ref = self._refine(feats, z, again, T_cw, np.ones(len(again), bool), work)
            if mask_ref.sum() >= mask.sum():
                T_cw, mask, matches = T_ref, mask_ref, again
            else:
                T_cw, mask = self._refine(feats, z, matches, T_cw, mask, work)
        else:
            T_cw, mask = self._refine(feats, z, matches, T_cw, mask, work)
        if self._correct_at(T_cw, feats):  # the keypoints moved with the refined motion: refine once more
            T_cw, mask = self._refine(feats, z, matches, T_cw, mask, work)
        n_inliers = int(mask.sum())
        if not self._accept(T_cw, n_inliers):
            return None
        return _Estimate(
            np.linalg.inv(T_cw), len(matches), n_inliers, used_bf, matches.feature_idx[mask], matches.map_idx[mask]
        )

    def _rolling_shutter(self, velocity: np.ndarray, dt_s: float) -> np.ndarray:
        return rolling_shutter_correct(
            self._uv_rolling, self._K, self.intrinsics.height, self.rolling_shutter_readout_s, velocity, dt_s,
            self._z,
        )

    def _smoothed_rate(self, motion: np.ndarray, dt_s: float) -> np.ndarray:
        """The motion rate at this frame: the last frame's `motion` over `dt_s`, smoothed with the earlier ones."""
        return smooth_rate(self._rate, motion_rate(motion, dt_s), dt_s, self.config.rolling_shutter_velocity_time_s)

    def _correct_at(self, T_cw: np.ndarray, feats: Features) -> bool:
        """Re-do the rolling-shutter correction with the motion from the last frame to the pose `T_cw` (the
        constant-velocity prediction lags behind when the rotation speed changes), smoothed with the earlier
        frames' motion. True if it was done."""
        if self.rolling_shutter_readout_s <= 0 or len(feats) == 0 or self._last_timestamp_s is None:
            return False
        dt = self._timestamp_s - self._last_timestamp_s
        if dt <= 0 or self._lost_frames > 0:
            return False
        motion = motion_over(self._smoothed_rate(np.linalg.inv(self._pose) @ np.linalg.inv(T_cw), dt), dt)
        feats.uv = self._rolling_shutter(motion, dt)
        self._rs_corrected = True
        self._correct_pending_keyframe(motion, dt)
        return True

    def _correct_pending_keyframe(self, motion: np.ndarray, dt_s: float) -> None:
        """The last frame became a keyframe before its motion was known (the first frame of a segment, a
        relocalized frame), so its new points kept the rolling shutter's skew and every later frame would track
        against a skewed map. With the motion from it to this frame, they are corrected in place (same order, so
        the matches stay valid)."""
        pending = self._pending_rs
        if pending is None:
            return
        uv = rolling_shutter_correct(
            pending.uv_rolling, self._K, self.intrinsics.height, self.rolling_shutter_readout_s, motion, dt_s,
            pending.z_m,
        )
        pts_w = self._world_points(uv, pending.z_m, pending.pose_world_cam)
        self.local_map.replace_newest_points(pending.seq, pending.first_point, pts_w)

    def _world_points(self, uv: np.ndarray, z_m: np.ndarray, pose_world_cam: np.ndarray) -> np.ndarray:
        """(N, 3) float32 world points of keypoints `uv` at depths `z_m` seen from `pose_world_cam`."""
        pts_c = self.intrinsics.backproject(uv.astype(np.float64), z_m)
        return (pts_c @ pose_world_cam[:3, :3].T + pose_world_cam[:3, 3]).astype(np.float32)

    def _accept(self, T_cw: np.ndarray, n_inliers: int) -> bool:
        if n_inliers < self.config.min_inliers:
            return False
        jump = np.linalg.norm(np.linalg.inv(T_cw)[:3, 3] - self._pose[:3, 3])
        return bool(jump <= self.config.max_frame_translation_m)

    def _predict(self, timestamp_s: float) -> np.ndarray:
        """Constant-velocity prediction of the camera-to-world pose at `timestamp_s`."""
        if self._velocity is None or self._last_timestamp_s is None or self._velocity_dt <= 0:
            return self._pose
        f = float(np.clip((timestamp_s - self._last_timestamp_s) / self._velocity_dt, 0.0, 3.0))
        rvec, _ = cv2.Rodrigues(self._velocity[:3, :3])
        step = np.eye(4)
        step[:3, :3], _ = cv2.Rodrigues(rvec * f)
        step[:3, 3] = self._velocity[:3, 3] * f
        return self._pose @ step

    def _track_window(self, feats: Features, z: np.ndarray, timestamp_s: float, work: TrackingWork) -> _Estimate | None:
        cfg = self.config
        if len(feats) < cfg.min_inliers:
            return None
        pred_wc = self._predict(timestamp_s)
        pred_cw = np.linalg.inv(pred_wc)
        matches = self._guided(pred_cw, feats, cfg.match_radius_px, work)
        used_bf = False
        if len(matches) < cfg.min_guided_matches:
            matches = self._guided(pred_cw, feats, 2.0 * cfg.match_radius_px, work)
        if len(matches) < cfg.min_guided_matches:
            matches = self._bruteforce(feats, work)
            used_bf = True
        return self._estimate(feats, z, matches, pred_cw, cfg.ransac_iterations, used_bf, work)

    def _relocalize(self, feats: Features, z: np.ndarray, work: TrackingWork) -> _Estimate | None:
        cfg = self.config
        if len(feats) < cfg.min_inliers:
            return None
        matches = self._bruteforce(feats, work)
        if len(matches) < cfg.min_inliers:
            return None
        return self._estimate(feats, z, matches, None, cfg.reloc_ransac_iterations, True, work)

    def _make_keyframe(
        self, rgb: np.ndarray, measured: FrameDepth, timestamp_s: float, feats: Features, z: np.ndarray,
        est: _Estimate | None, work: TrackingWork,
    ) -> Keyframe:
        cfg = self.config
        pose = self._pose.copy()
        new = z > 0
        if est is not None and len(est.inlier_map_idx):
            points, _, _ = self.local_map.arrays()
            kept_feat, kept_map = est.inlier_feature_idx, est.inlier_map_idx
            kept_pts = points[kept_map].astype(np.float32)
            new[kept_feat] = False
        else:
            kept_feat = np.zeros(0, np.int64)
            kept_map = np.zeros(0, np.int64)
            kept_pts = np.zeros((0, 3), np.float32)
        pts_w = self._world_points(feats.uv[new], z[new], pose)
        owned = np.concatenate([kept_feat, np.flatnonzero(new)])
        if self.rolling_shutter_readout_s > 0 and not self._rs_corrected and len(pts_w):
            self._pending_rs = _PendingCorrection(self._next_seq, len(kept_pts), self._uv_rolling[new], z[new], pose)
        entry = WindowKeyframe(
            seq=self._next_seq,
            pose_world_cam=pose.copy(),
            points_w=np.concatenate([kept_pts, pts_w]),
            descriptors=feats.descriptors[owned].copy(),
            octave=feats.octave[owned].astype(np.int8),
        )
        if cfg.local_ba:  # the points keep their ids through hand-overs; the keyframe records what it saw
            new_ids = np.arange(self._next_point_id, self._next_point_id + len(pts_w), dtype=np.int64)
            self._next_point_id += len(pts_w)
            entry.point_id = np.concatenate([self.local_map.point_ids()[kept_map], new_ids])
            entry.observations = Observations(
                entry.point_id.copy(), feats.uv[owned].astype(np.float32), z[owned].astype(np.float32),
                feats.octave[owned].astype(np.int8),
            )
        self.local_map.remove_points(kept_map)
        self.local_map.add(entry)
        work.map_points_created = len(pts_w)
        if cfg.local_ba:
            ba = adjust_window(
                self.local_map, self._K, cfg.local_ba_depth_baseline_m, self._extractor.scale_sigma,
                cfg.local_ba_fixed_keyframes, cfg.local_ba_rounds, cfg.local_ba_iterations,
            )
            work.ba_observations, work.ba_points, work.ba_iterations = ba.observations, ba.points, ba.iterations
            pose = entry.pose_world_cam.copy()  # adjusted with the window
            self._pose = pose.copy()
        kf = Keyframe(
            agent_id=self.agent_id,
            seq=self._next_seq,
            timestamp_s=float(timestamp_s),
            intrinsics=self.intrinsics,
            pose_world_cam=pose,
            rgb=np.ascontiguousarray(rgb, dtype=np.uint8).copy(),
            depth_m=np.ascontiguousarray(measured.image(work), dtype=np.float32).copy(),
            keypoints_uv=feats.uv.copy(),
            descriptors=feats.descriptors.copy(),
            segment=self._segment,
            camera_type=self._keypoint_depth.camera_type,
            baseline_m=self._keypoint_depth.baseline_m,
        )
        self._next_seq += 1
        self._last_kf_pose = pose
        return kf
