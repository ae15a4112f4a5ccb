"""Depth from a rectified stereo pair: ORB features matched along epipolar lines, as ORB-SLAM2's stereo mode.

Per frame (`match_stereo`, after Mur-Artal & Tardos 2017, `Frame::ComputeStereoMatches`):

1. ORB features are extracted on both images with the same settings. A right feature at row v and pyramid
   level l is a candidate for every left feature whose row lies within v +- 2 * scale^l (rectified rows are
   epipolar lines), whose level is l-1..l+1, and whose disparity u_L - u_R lies in [0, fx) (depth above one
   baseline). The best candidate by Hamming distance is kept if it is below 75 bits (ORB-SLAM2's
   (TH_HIGH + TH_LOW) / 2).
2. Sub-pixel refinement at the left feature's pyramid level: an 11x11 window around the left feature, each
   intensity taken relative to its centre pixel, slides +-5 px along the row of the right image around the
   match; the sum of absolute differences (SAD) is minimal at an inner offset or the match is dropped. The
   sub-pixel offset around that minimum (`Subpixel`): by default the least-squares fit of the left window to
   the right row linearly interpolated between the neighbouring columns (exact on whole-pixel shifts; 0.11 px
   median error on a rendered pair against the renderer's depth), or ORB-SLAM2's parabola through the
   minimum SAD and its two neighbours (0.1-0.2 px even on whole-pixel shifts, since the SAD is neither a
   parabola nor symmetric around its minimum; 0.22 px on the rendered pair). Offsets beyond +-1 px are
   dropped.
3. Matches whose SAD exceeds 1.5 x 1.4 x the median SAD of the frame are dropped (outliers).

Depth = fx * baseline / disparity, kept over the frontend's whole depth range (`max_depth_m`, 8 m by default,
as an RGB-D camera's) unless `max_depth_baselines` cuts it shorter. ORB-SLAM2 keeps depths only up to its
"close" threshold (about 40 baselines: 4.4 m on EuRoC's rig) for new map points and makes the farther ones
map points by triangulation between keyframes; this frontend has no triangulation, and it needs no cut:
tracking weighs a depth through its disparity residual bf/z_pred - bf/z_meas [px] (`slam.pose`), whose
sigma in pixels is the same at every depth, i.e. sigma_z = z^2 sigma_d / (b f): a far point constrains the
pose by as much as its disparity is worth. (On the 60 s basic route, the cut at 40 baselines alone gives
2x the APE of the whole range: README "Stereo cameras".)

A keyframe also carries a dense depth image for the cloud's occupancy map and keyframe points
(`dense_depth_m`): OpenCV's semi-global matching (3 paths) at half resolution, left-right checked, the
disparities doubled and the depth image brought back to full resolution by nearest neighbour (no depth is
mixed across an edge). It is computed only at keyframes, on the edge, so the cloud needs nothing but the
packet's camera model.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import cv2
import numpy as np

from simulator.camera import CameraType, StereoCamera
from simulator.slam.features import Features, OrbExtractor, to_gray
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.keypoint_depth import SensorImages
from simulator.slam.matching import hamming_rows

if TYPE_CHECKING:
    from simulator.slam.frontend import TrackingWork


class Subpixel(StrEnum):
    """How the sub-pixel disparity is found around the integer SAD minimum."""

    SAD_PARABOLA = "sad_parabola"  # ORB-SLAM2: a parabola through the SAD at the minimum and its neighbours
    INTERPOLATED_SSD = "interpolated_ssd"  # least squares against the linearly interpolated right row (exact)


@dataclass(frozen=True)
class StereoMatchConfig:
    """ORB-SLAM2's constants of its stereo matching (Frame.cc, ORBmatcher.h)."""

    max_hamming: int = 75  # (TH_HIGH 100 + TH_LOW 50) / 2 [bits]
    row_band: float = 2.0  # a right feature covers rows v +- row_band * scale^level
    sad_half_window_px: int = 5  # 11 x 11 window
    sad_search_px: int = 5  # slide +-5 px along the row
    outlier_factor: float = 1.5 * 1.4  # SAD beyond this x the median is an outlier
    min_depth_baselines: float = 1.0  # disparities below fx (depth above one baseline)
    max_depth_baselines: float | None = None  # if given, farther depths are dropped (ORB-SLAM2's close: 35-40 b)
    dense_max_depth_baselines: float = 40.0  # the keyframe's dense depth: SGBM at half resolution is coarser
    subpixel: Subpixel = Subpixel.INTERPOLATED_SSD
    dense_scale: float = 0.5  # dense matching resolution (keyframes only)
    dense_disparities: int = 64  # at dense_scale: full-resolution disparities up to 128 px
    dense_block_px: int = 5


@dataclass
class StereoMatch:
    depth_m: np.ndarray  # (N,) per left feature [m], 0 = no match
    u_right: np.ndarray  # (N,) matched right-image column [px], NaN = none
    sad: np.ndarray  # (N,) SAD of the refined match, NaN = none
    pairs_compared: int  # Hamming distances computed
    sad_windows: int  # SAD windows evaluated


class Pyramid:
    """The ORB pyramid of an image, built level by level as the matching asks: level l is the image scaled by
    1 / scale_factor^l (bilinear)."""

    def __init__(self, gray: np.ndarray, scale_factor: float) -> None:
        self.gray = gray
        self.scale_factor = scale_factor
        self._levels: dict[int, np.ndarray] = {0: gray}

    def level(self, level: int) -> np.ndarray:
        if level not in self._levels:
            h, w = self.gray.shape[:2]
            s = self.scale_factor**level
            size = (max(1, round(w / s)), max(1, round(h / s)))
            self._levels[level] = cv2.resize(self.gray, size, interpolation=cv2.INTER_LINEAR)
        return self._levels[level]


def _row_candidates(left: Features, right: Features, scales: np.ndarray, row_band: float,
                    max_disparity_px: float) -> tuple[np.ndarray, np.ndarray]:
    """(left i, right j) pairs with the right feature's rows floor(v_R - r) .. ceil(v_R + r), r = row_band x
    scale^level, holding the left feature's row floor(v_L), levels at most one apart and a disparity in
    [0, max_disparity_px]; one pass per right pyramid level, each a sorted search."""
    left_row = np.floor(left.uv[:, 1].astype(np.float64))
    left_u = left.uv[:, 0].astype(np.float64)
    pairs_l, pairs_r = [], []
    for level in np.unique(right.octave):
        rj_all = np.flatnonzero(right.octave == level)
        rj_all = rj_all[np.argsort(right.uv[rj_all, 1], kind="stable")]
        v_r = right.uv[rj_all, 1].astype(np.float64)
        r = row_band * scales[level]
        li_all = np.flatnonzero(np.abs(left.octave - level) <= 1)
        row = left_row[li_all]
        lo = np.searchsorted(v_r, row - r - 1.0, side="left")
        hi = np.searchsorted(v_r, row + r + 1.0, side="right")
        counts = hi - lo
        li = np.repeat(li_all, counts)
        offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        rj = rj_all[np.repeat(lo, counts) + offsets]
        v = right.uv[rj, 1].astype(np.float64)
        disparity = left_u[li] - right.uv[rj, 0]
        keep = (np.floor(v - r) <= left_row[li]) & (left_row[li] <= np.ceil(v + r)) & (disparity >= 0) & (
            disparity <= max_disparity_px
        )
        pairs_l.append(li[keep])
        pairs_r.append(rj[keep])
    if not pairs_l:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(pairs_l), np.concatenate(pairs_r)


def _best_per_left(li: np.ndarray, rj: np.ndarray, dist: np.ndarray, n_left: int) -> tuple[np.ndarray, np.ndarray,
                                                                                          np.ndarray]:
    """For each left feature its closest right candidate (ties: the lowest right index, as a strict < scan)."""
    key = dist.astype(np.int64) << 32 | rj
    best = np.full(n_left, np.iinfo(np.int64).max)
    np.minimum.at(best, li, key)
    found = np.flatnonzero(best != np.iinfo(np.int64).max)
    return found, best[found] & 0xFFFFFFFF, best[found] >> 32


def match_stereo(
    left: Features,
    right: Features,
    left_pyramid: Pyramid,
    right_pyramid: Pyramid,
    camera: StereoCamera,
    scale_factor: float,
    config: StereoMatchConfig = StereoMatchConfig(),
) -> StereoMatch:
    """Depth of each left feature from its epipolar match in the right image (module docstring)."""
    n = len(left)
    depth = np.zeros(n)
    u_right = np.full(n, np.nan)
    sad = np.full(n, np.nan)
    if n == 0 or len(right) == 0:
        return StereoMatch(depth, u_right, sad, 0, 0)
    scales = scale_factor ** np.arange(max(int(left.octave.max()), int(right.octave.max())) + 1)
    max_disparity = camera.intrinsics.fx / config.min_depth_baselines
    li, rj = _row_candidates(left, right, scales, config.row_band, max_disparity)
    dist = hamming_rows(left.descriptors, li, right.descriptors, rj)
    pairs = len(li)
    li, rj, dist = _best_per_left(li, rj, dist, n)
    good = dist < config.max_hamming
    li, rj = li[good], rj[good]
    windows = 0
    w, L = config.sad_half_window_px, config.sad_search_px
    for level in np.unique(left.octave[li]):
        at = left.octave[li] == level
        i, j = li[at], rj[at]
        s = scales[level]
        found, u_r, best = _refine_at_level(
            left.uv[i].astype(np.float64) / s, right.uv[j, 0].astype(np.float64) / s,
            left_pyramid.level(int(level)), right_pyramid.level(int(level)), w, L, config.subpixel,
        )
        windows += len(i) * (2 * L + 1)
        i, u_r, best = i[found], u_r[found] * s, best[found]
        d = left.uv[i, 0] - u_r
        ok = (d >= 0) & (d < max_disparity)
        i, u_r, best, d = i[ok], u_r[ok], best[ok], d[ok]
        d = np.where(d <= 0, 0.01, d)  # as ORB-SLAM2: a zero disparity is a very far point
        depth[i] = camera.bf / d
        u_right[i] = left.uv[i, 0] - d
        sad[i] = best
    matched = np.flatnonzero(np.isfinite(sad))
    if len(matched):
        median = np.sort(sad[matched])[len(matched) // 2]
        outlier = matched[sad[matched] >= config.outlier_factor * median]
        depth[outlier], u_right[outlier], sad[outlier] = 0.0, np.nan, np.nan
    return StereoMatch(depth, u_right, sad, pairs, windows)


def _refine_at_level(
    uv_left: np.ndarray, u_right0: np.ndarray, left: np.ndarray, right: np.ndarray, w: int, L: int,
    subpixel: Subpixel,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SAD search at one pyramid level (coordinates scaled to it): (found, sub-pixel right column, best SAD)."""
    m = len(uv_left)
    su = np.rint(uv_left[:, 0]).astype(np.int64)
    sv = np.rint(uv_left[:, 1]).astype(np.int64)
    su_r = np.rint(u_right0).astype(np.int64)
    h, width = left.shape[:2]
    inside = (sv - w >= 0) & (sv + w < h) & (su - w >= 0) & (su + w < width) & (su_r - L - w >= 0) & (
        su_r + L + w < right.shape[1]
    )
    found = np.zeros(m, bool)
    u_out = np.full(m, np.nan)
    best_out = np.full(m, np.nan)
    idx = np.flatnonzero(inside)
    if len(idx) == 0:
        return found, u_out, best_out
    side = np.arange(-w, w + 1)
    rows = sv[idx, None] + side  # (K, 2w+1)
    # intensities relative to each window's centre; int16 holds every difference (|.| <= 510)
    patch_l = left[rows[:, :, None], (su[idx, None] + side)[:, None, :]].astype(np.int16)
    patch_l -= patch_l[:, w : w + 1, w : w + 1]
    strip_cols = su_r[idx, None] + np.arange(-L - w, L + w + 1)  # (K, 2L+2w+1)
    strip = right[rows[:, :, None], strip_cols[:, None, :]].astype(np.int16)
    dists = np.empty((len(idx), 2 * L + 1))
    for offset in range(2 * L + 1):  # the window at offset - L, relative to its own centre
        window = strip[:, :, offset : offset + 2 * w + 1] - strip[:, w : w + 1, offset + w : offset + w + 1]
        dists[:, offset] = np.abs(window - patch_l).sum(axis=(1, 2), dtype=np.int32)
    inc = np.argmin(dists, axis=1)  # the first minimum, as a strict < scan
    inner = (inc > 0) & (inc < 2 * L)
    k = np.flatnonzero(inner)
    if subpixel == Subpixel.INTERPOLATED_SSD:
        delta = _interpolated_ssd_offset(patch_l[k], strip[k], inc[k], w)
    else:
        d1, d2, d3 = dists[k, inc[k] - 1], dists[k, inc[k]], dists[k, inc[k] + 1]
        denom = 2.0 * (d1 + d3 - 2.0 * d2)
        with np.errstate(divide="ignore", invalid="ignore"):
            delta = (d1 - d3) / denom
    ok = np.isfinite(delta) & (np.abs(delta) <= 1.0)
    k, delta = k[ok], delta[ok]
    target = idx[k]
    found[target] = True
    u_out[target] = su_r[target] + (inc[k] - L) + delta
    best_out[target] = dists[k, inc[k]]
    return found, u_out, best_out


def _interpolated_ssd_offset(patch_l: np.ndarray, strip: np.ndarray, inc: np.ndarray, w: int) -> np.ndarray:
    """Sub-pixel offset in [-1, 1] around the integer minimum `inc` that minimises the sum of squared
    differences between the left window and the right row linearly interpolated between neighbouring columns,
    both windows taken relative to their mean (a brightness offset between the cameras cancels). On each side
    the interpolated window is Q0 + t (Q+-1 - Q0), t in [0, 1], so the cost is a quadratic in t with a
    closed-form minimum; the side with the lower cost wins. Exact where the right image is the left shifted
    by a whole pixel (Q0 = P: offset 0) or by a linearly interpolated fraction."""
    n, side = len(inc), 2 * w + 1
    cols = inc[:, None] + np.arange(-1, side + 1)  # the windows at inc-1, inc, inc+1 share these columns
    band = np.take_along_axis(strip, np.broadcast_to(cols[:, None, :], (n, side, side + 2)), axis=2).astype(np.float64)
    q = np.stack([band[:, :, o : o + side] for o in range(3)], axis=1).reshape(n, 3, -1)  # Q-1, Q0, Q+1
    q -= q.mean(axis=2, keepdims=True)
    p = patch_l.reshape(n, -1).astype(np.float64)
    p -= p.mean(axis=1, keepdims=True)
    e0 = q[:, 1] - p
    best_cost = (e0 * e0).sum(axis=1)
    delta = np.zeros(n)
    for sign, neighbour in ((-1.0, 0), (1.0, 2)):
        g = q[:, neighbour] - q[:, 1]
        gg = (g * g).sum(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.clip(-(e0 * g).sum(axis=1) / gg, 0.0, 1.0)
        t = np.where(gg > 0, t, 0.0)
        cost = ((e0 + t[:, None] * g) ** 2).sum(axis=1)
        better = cost < best_cost
        best_cost = np.where(better, cost, best_cost)
        delta = np.where(better, sign * t, delta)
    return delta


def dense_depth_m(left: np.ndarray, right: np.ndarray, camera: StereoCamera, min_depth_m: float, max_depth_m: float,
                  config: StereoMatchConfig = StereoMatchConfig()) -> tuple[np.ndarray, int]:
    """(H, W) float32 depth [m] (0 = none) by semi-global matching at `dense_scale`, and the disparity
    cells evaluated (pixels x disparities, for the cost model)."""
    h, w = left.shape[:2]
    s = config.dense_scale
    size = (max(1, round(w * s)), max(1, round(h * s)))
    small_l = cv2.resize(left, size, interpolation=cv2.INTER_AREA)
    small_r = cv2.resize(right, size, interpolation=cv2.INTER_AREA)
    block = config.dense_block_px
    sgbm = cv2.StereoSGBM.create(
        minDisparity=0, numDisparities=config.dense_disparities, blockSize=block, P1=8 * block * block,
        P2=32 * block * block, disp12MaxDiff=1, uniquenessRatio=10, speckleWindowSize=50, speckleRange=2,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    disparity_16 = sgbm.compute(small_l, small_r)  # fixed point, 1/16 px; negative = invalid
    disparity = np.where(disparity_16 > 0, disparity_16.astype(np.float32) / (16.0 * s), 0.0)
    depth = camera.depth_m(disparity).astype(np.float32)
    far = min(max_depth_m, config.dense_max_depth_baselines * camera.baseline_m)
    depth[(depth < min_depth_m) | (depth > far)] = 0.0
    full = cv2.resize(depth, (w, h), interpolation=cv2.INTER_NEAREST)
    return np.ascontiguousarray(full, dtype=np.float32), size[0] * size[1] * config.dense_disparities


class _StereoFrameDepth:
    def __init__(self, owner: StereoKeypoints, keypoint_depth_m: np.ndarray, left: np.ndarray, right: np.ndarray):
        self.keypoint_depth_m = keypoint_depth_m
        self._owner = owner
        self._left, self._right = left, right

    def image(self, work: TrackingWork) -> np.ndarray:
        o = self._owner
        depth, cells = dense_depth_m(self._left, self._right, o.camera, o.min_depth_m, o.max_depth_m, o.config)
        work.dense_disparity_cells += cells
        return depth


class StereoKeypoints:
    """Stereo: the keypoints' depths from epipolar matching against the rectified right image."""

    camera_type = CameraType.STEREO

    def __init__(self, frontend: FrontendConfig, camera: StereoCamera,
                 config: StereoMatchConfig = StereoMatchConfig()) -> None:
        self.camera = camera
        self.baseline_m = camera.baseline_m
        self.config = config
        self.scale_factor = frontend.orb_scale_factor
        self.min_depth_m = frontend.min_depth_m
        self.max_depth_m = frontend.max_depth_m
        if config.max_depth_baselines is not None:
            self.max_depth_m = min(self.max_depth_m, config.max_depth_baselines * camera.baseline_m)
        self._extractor = OrbExtractor(frontend)  # the same ORB settings on the right image

    def measure(self, feats: Features, images: SensorImages, work: TrackingWork) -> _StereoFrameDepth:
        if images.right is None:
            raise ValueError("a stereo frontend needs the frame's right image")
        gray, right_gray = images.gray, to_gray(images.right)
        right_feats = self._extractor.extract(right_gray)
        work.stereo_features_extracted += len(right_feats)
        match = match_stereo(
            feats, right_feats, Pyramid(gray, self.scale_factor), Pyramid(right_gray, self.scale_factor), self.camera,
            self.scale_factor, self.config,
        )
        work.stereo_pairs_compared += match.pairs_compared
        work.stereo_sad_windows += match.sad_windows
        z = np.where((match.depth_m >= self.min_depth_m) & (match.depth_m <= self.max_depth_m), match.depth_m, 0.0)
        return _StereoFrameDepth(self, z, gray, right_gray)
