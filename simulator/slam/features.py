"""ORB feature extraction with grid bucketing, so features spread over the whole image.

OpenCV's ORB picks the strongest corners globally, which on textured patches leaves the rest of the image
empty and makes PnP poorly conditioned. Here ORB detects 1.5 times the budget, the image is split in a
`grid_cols` x `grid_rows` grid, every cell keeps its strongest corners up to an equal quota, and the
remaining budget goes to the strongest leftovers anywhere. An image yielding less than half the budget is
retried with a lower FAST threshold.

Given the frame's depth validity, detection is restricted to pixels with a depth reading when most of the
image's corners lie where the sensor has none (`depth_mask_share`): down a long corridor the strongly
textured far end is beyond the sensor's range and would take nearly all of the budget, leaving a handful
of corners on the near floor and walls, the only ones an RGB-D frontend can turn into map points. The
share is measured with a cheap FAST pass on the full-resolution image (~1 ms); OpenCV's masked ORB costs
~3 ms more than the unmasked one, so the mask is only used when it matters.
"""

from __future__ import annotations

from dataclasses import dataclass
from operator import attrgetter

import cv2
import numpy as np

from simulator.slam.frontend_config import FrontendConfig

_RESPONSE, _OCTAVE = attrgetter("response"), attrgetter("octave")  # of a cv2.KeyPoint


@dataclass
class Features:
    uv: np.ndarray  # (N, 2) float32 pixel coordinates
    descriptors: np.ndarray  # (N, 32) uint8
    octave: np.ndarray  # (N,) int32 pyramid level

    def __len__(self) -> int:
        return len(self.uv)

    @staticmethod
    def empty() -> Features:
        return Features(np.zeros((0, 2), np.float32), np.zeros((0, 32), np.uint8), np.zeros(0, np.int32))


def to_gray(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) RGB or (H, W) grey uint8 -> (H, W) grey uint8."""
    if rgb.ndim == 2:
        return rgb
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


def bucket_select(
    uv: np.ndarray, response: np.ndarray, width: int, height: int, cols: int, rows: int, n: int
) -> np.ndarray:
    """Indices of at most `n` corners: an equal quota per grid cell by response, the rest by response."""
    if len(uv) <= n:
        return np.arange(len(uv))
    cx = np.clip((uv[:, 0] * cols / width).astype(np.int64), 0, cols - 1)
    cy = np.clip((uv[:, 1] * rows / height).astype(np.int64), 0, rows - 1)
    cell = cy * cols + cx
    quota = max(1, n // (cols * rows))
    # sort by cell, then by decreasing response; rank within each cell
    order = np.lexsort((-response, cell))
    sorted_cell = cell[order]
    first = np.searchsorted(sorted_cell, sorted_cell, side="left")
    rank = np.arange(len(order)) - first
    chosen = order[rank < quota]
    if len(chosen) < n:
        rest = order[rank >= quota]
        rest = rest[np.argsort(-response[rest], kind="stable")][: n - len(chosen)]
        chosen = np.concatenate([chosen, rest])
    elif len(chosen) > n:
        chosen = chosen[np.argsort(-response[chosen], kind="stable")][:n]
    return np.sort(chosen)


class OrbExtractor:
    """Grid-bucketed ORB (OpenCV) with a fixed budget of `n_features` per frame."""

    def __init__(self, config: FrontendConfig) -> None:
        self.config = config
        self._detector = cv2.ORB.create(
            nfeatures=(3 * config.n_features) // 2,
            scaleFactor=config.orb_scale_factor,
            nlevels=config.orb_levels,
            fastThreshold=config.orb_fast_threshold,
        )
        self._weak_detector = cv2.ORB.create(
            nfeatures=(3 * config.n_features) // 2,
            scaleFactor=config.orb_scale_factor,
            nlevels=config.orb_levels,
            fastThreshold=config.orb_min_fast_threshold,
        )
        self._fast = cv2.FastFeatureDetector.create(config.orb_fast_threshold, True)
        self.scale_sigma = config.orb_scale_factor ** np.arange(config.orb_levels)  # pixel noise per level
        self.last_used_depth_mask = False

    def detection_mask(self, gray: np.ndarray, depth_m: np.ndarray | None) -> np.ndarray | None:
        """uint8 mask of the pixels with depth in range, if at least `depth_mask_share` of the image's FAST
        corners lack depth; else None (detect everywhere)."""
        cfg = self.config
        if depth_m is None or cfg.depth_mask_share > 1.0:
            return None
        if cfg.depth_mask_share > 0.0:
            uv = cv2.KeyPoint.convert(self._fast.detect(gray, None))
            if len(uv) == 0:
                return None
            px = np.asarray(uv).astype(np.int64)  # FAST corners sit on integer pixels
            z = depth_m[px[:, 1], px[:, 0]]
            depthless = 1.0 - float(np.count_nonzero((z >= cfg.min_depth_m) & (z <= cfg.max_depth_m))) / len(z)
            if depthless < cfg.depth_mask_share:
                return None
        mask = ((depth_m >= cfg.min_depth_m) & (depth_m <= cfg.max_depth_m)).view(np.uint8)  # NaN, inf: 0
        r = cfg.depth_patch_radius_px  # the depth sampler needs the whole patch around a corner
        if r > 0:
            return np.asarray(cv2.erode(mask, np.ones((2 * r + 1, 2 * r + 1), np.uint8)), dtype=np.uint8)
        return mask

    def extract(self, gray: np.ndarray, depth_m: np.ndarray | None = None) -> Features:
        """Features of a grey image; with `depth_m` (registered depth [m], 0 = none) detection avoids
        depthless pixels when most corners are there."""
        cfg = self.config
        mask = self.detection_mask(gray, depth_m)
        self.last_used_depth_mask = mask is not None
        # one detectAndCompute (a separate compute() would build the pyramid a second time)
        keypoints, descriptors = self._detector.detectAndCompute(gray, mask)
        if len(keypoints) < cfg.n_features // 2:
            keypoints, descriptors = self._weak_detector.detectAndCompute(gray, mask)
        if descriptors is None or not keypoints:
            return Features.empty()
        uv = np.asarray(cv2.KeyPoint.convert(keypoints), dtype=np.float32).reshape(-1, 2)
        # np.fromiter over attrgetter: half the cost of building a list of tuples first
        response = np.fromiter(map(_RESPONSE, keypoints), np.float32, len(keypoints))
        octave = np.fromiter(map(_OCTAVE, keypoints), np.int32, len(keypoints))
        height, width = gray.shape[:2]
        keep = bucket_select(uv, response, width, height, cfg.grid_cols, cfg.grid_rows, cfg.n_features)
        return Features(uv[keep], np.ascontiguousarray(descriptors[keep], dtype=np.uint8), octave[keep])
