"""The edge's sliding-window local map: the map points of the last W keyframes (eq. 1-2's W·m_win).

Each keyframe in the window owns 3D points (world frame) with ORB descriptors, plus its pose. A new
keyframe takes over the points its features were tracked against (their coordinates unchanged, the
descriptor refreshed, removed from the older owner), and creates new points from its depth image for
its other features: a point that stays in view survives the keyframe that created it and does not
drift, as ORB-SLAM's map points do, and no point is held twice. Images are not kept here (the upload queue holds the
packets). When a (W+1)-th keyframe arrives the oldest one leaves with all its points. `nbytes` is the real
byte count of these arrays: per keyframe m_win = m_pose + N_points · m_point with m_point = 12 B of float32
coordinates + 32 B of descriptor (+ 1 B of pyramid level), plus, with the window's bundle adjustment
(slam/window_ba.py), each point's id and the keyframe's observations (`Observations`).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass
class Observations:
    """What a keyframe saw when it was made: the point of each of its features that has one (kept or new), the
    feature's undistorted (rolling-shutter-corrected) position, its depth (0: none) and pyramid level."""

    point_id: np.ndarray  # (K,) int64
    uv: np.ndarray  # (K, 2) float32 [px]
    z_m: np.ndarray  # (K,) float32
    level: np.ndarray  # (K,) int8

    @property
    def nbytes(self) -> int:
        return int(self.point_id.nbytes + self.uv.nbytes + self.z_m.nbytes + self.level.nbytes)


@dataclass
class WindowKeyframe:
    seq: int
    pose_world_cam: np.ndarray  # (4, 4) float64
    points_w: np.ndarray  # (M, 3) float32, world frame
    descriptors: np.ndarray  # (M, 32) uint8
    octave: np.ndarray  # (M,) int8 pyramid level of the observation
    point_id: np.ndarray | None = None  # (M,) int64 ids of the owned points (with the window's bundle adjustment)
    observations: Observations | None = None

    @property
    def nbytes(self) -> int:
        own = self.pose_world_cam.nbytes + self.points_w.nbytes + self.descriptors.nbytes + self.octave.nbytes
        ids = self.point_id.nbytes if self.point_id is not None else 0
        obs = self.observations.nbytes if self.observations is not None else 0
        return int(own + ids + obs)


class LocalMap:
    """Sliding window of the last `capacity` keyframes' map points, with cached concatenated arrays."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"window capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self._window: deque[WindowKeyframe] = deque()
        self._stacked: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self._window)

    @property
    def keyframes(self) -> list[WindowKeyframe]:
        return list(self._window)

    @property
    def n_points(self) -> int:
        return sum(len(k.points_w) for k in self._window)

    def add(self, entry: WindowKeyframe) -> WindowKeyframe | None:
        """Insert a keyframe; returns the one that slid out of the window, if any."""
        self._window.append(entry)
        self._stacked = None
        if len(self._window) > self.capacity:
            return self._window.popleft()
        return None

    def remove_points(self, global_idx: np.ndarray) -> None:
        """Drop points (indices into `arrays()`) from the keyframes that own them."""
        if len(global_idx) == 0:
            return
        _, _, slot = self.arrays()
        starts = np.concatenate([[0], np.cumsum([len(k.points_w) for k in self._window])])
        for i, k in enumerate(self._window):
            mine = global_idx[slot[global_idx] == i] - starts[i]
            if len(mine) == 0:
                continue
            keep = np.ones(len(k.points_w), bool)
            keep[mine] = False
            k.points_w, k.descriptors, k.octave = k.points_w[keep], k.descriptors[keep], k.octave[keep]
            if k.point_id is not None:
                k.point_id = k.point_id[keep]
        self._stacked = None

    def point_ids(self) -> np.ndarray:
        """(M,) ids of the points of `arrays()`, in its order (every keyframe must carry `point_id`)."""
        ids = [k.point_id for k in self._window]
        if any(i is None for i in ids):
            raise ValueError("a window keyframe has no point ids")
        return np.concatenate([i for i in ids if i is not None]) if ids else np.zeros(0, np.int64)

    def set_points(self, global_idx: np.ndarray, points_w: np.ndarray) -> None:
        """Overwrite points (indices into `arrays()`) in the keyframes that own them."""
        _, _, slot = self.arrays()
        starts = np.concatenate([[0], np.cumsum([len(k.points_w) for k in self._window])])
        for i, k in enumerate(self._window):
            mine = slot[global_idx] == i
            if mine.any():
                k.points_w[global_idx[mine] - starts[i]] = points_w[mine]
        self._stacked = None

    def replace_newest_points(self, seq: int, start: int, points_w: np.ndarray) -> bool:
        """Overwrite the newest keyframe's points from position `start` on (same count and order, so indices into
        `arrays()` stay valid), if the newest keyframe is `seq`. True if it was."""
        if not self._window or self._window[-1].seq != seq:
            return False
        self._window[-1].points_w[start : start + len(points_w)] = points_w
        self._stacked = None
        return True

    def clear(self) -> None:
        self._window.clear()
        self._stacked = None

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(points_w (M, 3) float64, descriptors (M, 32) uint8, window slot (M,) int32), newest last."""
        if self._stacked is None:
            if not self._window:
                self._stacked = (np.zeros((0, 3)), np.zeros((0, 32), np.uint8), np.zeros(0, np.int32))
            else:
                points = np.concatenate([k.points_w for k in self._window]).astype(np.float64)
                desc = np.ascontiguousarray(np.concatenate([k.descriptors for k in self._window]))
                slot = np.concatenate(
                    [np.full(len(k.points_w), i, np.int32) for i, k in enumerate(self._window)]
                )
                self._stacked = (points, desc, slot)
        return self._stacked

    @property
    def nbytes(self) -> int:
        """Bytes the window holds (W · m_win): poses, point coordinates, descriptors, levels."""
        return sum(k.nbytes for k in self._window)
