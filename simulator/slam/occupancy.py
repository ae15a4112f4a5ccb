"""2D log-odds occupancy grid (paper eq. 5-7) fed by planar depth scans.

The grid lives on the fixed lattice of cells `[i * res, (i + 1) * res)` of its frame (the floor plane x-y
of a z-up frame), so grids of the same resolution line up cell for cell whatever area they cover; the
array grows on demand. Cells start at the prior L_0 and are "unknown" until a ray touches them.

One keyframe is one observation z_t: its depth image as a 2-D scan with one ray per image column
(`depth_scan.planar_scan`), cast from the keyframe's current pose (`integrate_scan`). Eq. 7 along the
rays: a ray ending on an obstacle at range r marks the cells it crosses with |r - d_i| < delta occupied
(and always the cell holding its end) and clears the cells closer than r - delta; a ray without a
return clears up to its range. The scan's rays are about one pixel (0.1 degree) apart, so instead of
walking each of them to the sensor the cleared area is filled as the polygon through the sensor and the
rays' clearing ends (rays further apart than `FAN_GAP_RAD`, e.g. on both
sides of columns without any reading, close one polygon and start the next): a cell is free when its
centre lies inside. A cell touched twice in one keyframe is updated once, occupied winning over free;
then eq. 6 adds L_inv - L_0 and the result is clamped.

`integrate_rays` is the same model walked ray by ray on exact grid-line crossings (`traversed_cells`),
for sparse rays and as the reference the polygon fill is tested against.
"""

import logging
from dataclasses import dataclass

import cv2
import numpy as np

from simulator.slam.depth_scan import PlanarScan

logger = logging.getLogger(__name__)

_GROW_CELLS = 64  # pad the array by this many cells when it has to grow
FAN_GAP_RAD = 0.01  # adjacent scan rays further apart than this (about 5 columns at VGA) are not bridged
_FILL_SHIFT = 8  # fractional bits of the polygon vertices handed to cv2.fillPoly


@dataclass(frozen=True)
class InverseSensorModel:
    """Eq. 7's parameters (log-odds) and the clamping bounds."""

    l_occ: float = 0.85
    l_free: float = -0.62
    l_prior: float = 0.0
    l_min: float = -2.0
    l_max: float = 3.5
    delta_m: float = 0.05


def log_odds(p: np.ndarray | float) -> np.ndarray:
    """Eq. 5: L = log(p / (1 - p))."""
    p = np.asarray(p, dtype=np.float64)
    return np.log(p / (1.0 - p))


def probability(log_odds_values: np.ndarray) -> np.ndarray:
    """Inverse of eq. 5: p = 1 - 1 / (1 + exp(L))."""
    return 1.0 - 1.0 / (1.0 + np.exp(np.asarray(log_odds_values, dtype=np.float64)))


def traversed_cells(
    start_xy: np.ndarray, directions: np.ndarray, lengths: np.ndarray, resolution_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Cells (M, 2) int64 (ix, iy) crossed by the segments start + t * dir, t in [0, length], and the
    index (M,) of the ray each belongs to; `start_xy` is one point (2,) for all rays or one per ray (R, 2).
    Exact: the start cell, plus the cell entered at every grid-line crossing (a crossing through a cell
    corner counts on both axes); a cell may appear more than once."""
    res = resolution_m
    n_rays = len(lengths)
    starts = np.broadcast_to(np.asarray(start_xy, dtype=np.float64), (n_rays, 2))
    cells_out = [np.floor(starts / res).astype(np.int64)]
    rays_out = [np.arange(n_rays)]
    for axis in (0, 1):
        other = 1 - axis
        d = directions[:, axis]
        s = starts[:, axis]
        e = s + d * lengths
        lo = np.ceil(np.minimum(s, e) / res).astype(np.int64)
        hi = np.floor(np.maximum(s, e) / res).astype(np.int64)
        moving = d != 0.0
        count = np.where(moving, np.maximum(hi - lo + 1, 0), 0)
        total = int(count.sum())
        if total == 0:
            continue
        ray = np.repeat(np.arange(n_rays), count)
        offsets = np.cumsum(count) - count
        k = lo[ray] + (np.arange(total) - offsets[ray])
        # k * res and s / res round differently: a crossing counted at the segment's end can come out
        # a hair beyond it (with a subnormal direction the quotient overflows): it is at the end
        with np.errstate(over="ignore"):
            t = np.clip((k * res - s[ray]) / d[ray], 0.0, lengths[ray])
        # the other coordinate just past the crossing, so a crossing through a corner enters the diagonal cell
        o = np.floor((starts[ray, other] + directions[ray, other] * (t + 1e-9)) / res).astype(np.int64)
        cell = np.empty((total, 2), dtype=np.int64)
        cell[:, axis] = k - (d[ray] < 0)  # the cell the segment enters at this crossing
        cell[:, other] = o
        cells_out.append(cell)
        rays_out.append(ray)
    return np.concatenate(cells_out), np.concatenate(rays_out)


class OccupancyGrid:
    """A growing 2D log-odds grid on the lattice of `resolution_m` cells anchored at the frame origin."""

    def __init__(self, resolution_m: float, model: InverseSensorModel | None = None) -> None:
        if resolution_m <= 0:
            raise ValueError(f"resolution_m must be positive, got {resolution_m}")
        self.resolution_m = float(resolution_m)
        self.model = model or InverseSensorModel()
        self.origin_cell = np.zeros(2, dtype=np.int64)  # (ix, iy) of array element [0, 0]
        self.log_odds = np.zeros((0, 0), dtype=np.float32)  # indexed [iy - oy, ix - ox]
        self.observed = np.zeros((0, 0), dtype=bool)

    # ---------------------------------------------------------------- geometry
    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.log_odds.shape[0]), int(self.log_odds.shape[1]))

    def bounds_cells(self) -> tuple[int, int, int, int]:
        """(ix_min, iy_min, ix_end, iy_end), end exclusive."""
        ox, oy = (int(v) for v in self.origin_cell)
        return ox, oy, ox + self.shape[1], oy + self.shape[0]

    def _ensure(self, ix_min: int, iy_min: int, ix_end: int, iy_end: int) -> None:
        gx0, gy0, gx1, gy1 = self.bounds_cells()
        if self.log_odds.size and ix_min >= gx0 and iy_min >= gy0 and ix_end <= gx1 and iy_end <= gy1:
            return
        if self.log_odds.size:
            ix_min, iy_min = min(ix_min, gx0), min(iy_min, gy0)
            ix_end, iy_end = max(ix_end, gx1), max(iy_end, gy1)
        ix_min, iy_min = ix_min - _GROW_CELLS, iy_min - _GROW_CELLS
        ix_end, iy_end = ix_end + _GROW_CELLS, iy_end + _GROW_CELLS
        lo = np.full((iy_end - iy_min, ix_end - ix_min), self.model.l_prior, dtype=np.float32)
        ob = np.zeros(lo.shape, dtype=bool)
        if self.log_odds.size:
            sy, sx = gy0 - iy_min, gx0 - ix_min
            lo[sy : sy + self.shape[0], sx : sx + self.shape[1]] = self.log_odds
            ob[sy : sy + self.shape[0], sx : sx + self.shape[1]] = self.observed
        self.log_odds, self.observed = lo, ob
        self.origin_cell = np.array([ix_min, iy_min], dtype=np.int64)

    # ---------------------------------------------------------------- updates
    def integrate_rays(self, sensor_xy: np.ndarray, endpoints_xy: np.ndarray, hit: np.ndarray | None = None) -> int:
        """One observation: rays from `sensor_xy` (2,) to `endpoints_xy` (R, 2), each ending on an obstacle
        unless `hit` (R,) says it is free up to its end. Returns the cells updated."""
        m = self.model
        res = self.resolution_m
        sensor_xy = np.asarray(sensor_xy, dtype=np.float64)
        endpoints_xy = np.asarray(endpoints_xy, dtype=np.float64).reshape(-1, 2)
        hits = np.ones(len(endpoints_xy), dtype=bool) if hit is None else np.asarray(hit, dtype=bool)
        diff = endpoints_xy - sensor_xy
        r = np.hypot(diff[:, 0], diff[:, 1])
        keep = r > 1e-9
        if not np.any(keep):
            return 0
        diff, r, endpoints_xy, hits = diff[keep], r[keep], endpoints_xy[keep], hits[keep]
        end_cells = np.floor(endpoints_xy / res).astype(np.int64)
        directions = diff / r[:, None]
        reach = np.where(hits, r + m.delta_m, r)
        cells, ray = traversed_cells(sensor_xy, directions, reach, res)
        d = np.hypot((cells[:, 0] + 0.5) * res - sensor_xy[0], (cells[:, 1] + 0.5) * res - sensor_xy[1])
        rr, rh = r[ray], hits[ray]
        occ = rh & (np.abs(rr - d) < m.delta_m)
        free = np.where(rh, d < rr - m.delta_m, d < rr)
        # Every crossed cell lies in the box of the segments' ends (one cell of margin against rounding).
        far = sensor_xy + directions * reach[:, None]
        lo_xy = np.floor(np.minimum(far.min(axis=0), sensor_xy) / res).astype(np.int64) - 1
        hi_xy = np.floor(np.maximum(far.max(axis=0), sensor_xy) / res).astype(np.int64) + 2
        self._ensure(int(lo_xy[0]), int(lo_xy[1]), int(hi_xy[0]), int(hi_xy[1]))
        # Scratch over the touched box: 1 = free, 2 = occupied (written last, so it wins).
        bw, bh = int(hi_xy[0] - lo_xy[0]), int(hi_xy[1] - lo_xy[1])
        flat = (cells[:, 1] - lo_xy[1]) * bw + (cells[:, 0] - lo_xy[0])
        scratch = np.zeros(bh * bw, dtype=np.uint8)
        scratch[flat[free]] = 1
        scratch[flat[occ]] = 2
        ends = end_cells[hits]
        scratch[(ends[:, 1] - lo_xy[1]) * bw + (ends[:, 0] - lo_xy[0])] = 2
        return self._apply(scratch.reshape(bh, bw), int(lo_xy[0]), int(lo_xy[1]))

    def integrate_scan(self, sensor_xy: np.ndarray, heading_rad: float, scan: PlanarScan) -> int:
        """One observation: `scan`'s rays from `sensor_xy` (2,), bearing 0 along `heading_rad`.
        Returns the cells updated."""
        if len(scan) == 0:
            return 0
        m = self.model
        res = self.resolution_m
        s = np.asarray(sensor_xy, dtype=np.float64)
        angle = heading_rad + scan.bearing_rad.astype(np.float64)
        direction = np.stack([np.cos(angle), np.sin(angle)], axis=1)
        r = scan.range_m.astype(np.float64)
        ends = s + direction * r[:, None]
        clear = np.where(scan.hit, np.maximum(r - m.delta_m, 0.0), r)  # eq. 7: free before r - delta
        clear_ends = s + direction * clear[:, None]
        lo = np.floor(np.minimum(ends.min(axis=0), s) / res).astype(np.int64) - 1
        hi = np.floor(np.maximum(ends.max(axis=0), s) / res).astype(np.int64) + 2
        self._ensure(int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1]))
        bw, bh = int(hi[0] - lo[0]), int(hi[1] - lo[1])
        scratch = np.zeros((bh, bw), dtype=np.uint8)
        # Pixel (i, j) of the scratch is cell lo + (i, j); OpenCV puts pixel centres on integer coordinates.
        scale = float(1 << _FILL_SHIFT)
        to_px = lambda p: np.rint((p / res - lo - 0.5) * scale).astype(np.int32)  # noqa: E731
        breaks = np.flatnonzero(np.diff(scan.bearing_rad) > FAN_GAP_RAD) + 1
        sensor_px = to_px(s[None, :])
        fans = [np.concatenate([sensor_px, to_px(clear_ends[a:b])]) for a, b in zip(
            np.concatenate([[0], breaks]), np.concatenate([breaks, [len(r)]]), strict=True)]
        cv2.fillPoly(scratch, fans, 1, lineType=cv2.LINE_8, shift=_FILL_SHIFT)
        # Eq. 7's occupied band |r - d_i| < delta: the cells the ray crosses near its end, plus the end cell.
        h = scan.hit
        back = np.minimum(r[h], m.delta_m + res)
        cells, ray = traversed_cells(ends[h] - direction[h] * back[:, None], direction[h], back + m.delta_m, res)
        d = np.hypot((cells[:, 0] + 0.5) * res - s[0], (cells[:, 1] + 0.5) * res - s[1])
        band = cells[np.abs(r[h][ray] - d) < m.delta_m] - lo
        end_cells = np.floor(ends[h] / res).astype(np.int64) - lo
        scratch[band[:, 1], band[:, 0]] = 2
        scratch[end_cells[:, 1], end_cells[:, 0]] = 2
        return self._apply(scratch, int(lo[0]), int(lo[1]))

    def _apply(self, scratch: np.ndarray, x0: int, y0: int) -> int:
        """Eq. 6 over a box of this observation's classes (1 = free, 2 = occupied) at cell (x0, y0)."""
        m = self.model
        bh, bw = scratch.shape
        ox, oy = (int(v) for v in self.origin_cell)
        view = self.log_odds[y0 - oy : y0 - oy + bh, x0 - ox : x0 - ox + bw]
        seen = self.observed[y0 - oy : y0 - oy + bh, x0 - ox : x0 - ox + bw]
        occ_mask = scratch == 2
        free_mask = scratch == 1
        view[occ_mask] = np.clip(view[occ_mask] + np.float32(m.l_occ - m.l_prior), m.l_min, m.l_max)
        view[free_mask] = np.clip(view[free_mask] + np.float32(m.l_free - m.l_prior), m.l_min, m.l_max)
        seen |= occ_mask | free_mask
        return int(np.count_nonzero(occ_mask) + np.count_nonzero(free_mask))

    def reset(self) -> None:
        self.origin_cell = np.zeros(2, dtype=np.int64)
        self.log_odds = np.zeros((0, 0), dtype=np.float32)
        self.observed = np.zeros((0, 0), dtype=bool)

    # ---------------------------------------------------------------- read-out
    def probability_grid(self, p_unknown: float = -1.0, bounds: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """Occupancy probabilities (rows = y, row 0 at the lowest y) with `p_unknown` where unobserved,
        over `bounds` (ix_min, iy_min, ix_end, iy_end) if given, else over the whole array."""
        if bounds is None:
            bounds = self.bounds_cells()
        bx0, by0, bx1, by1 = bounds
        out = np.full((by1 - by0, bx1 - bx0), p_unknown, dtype=np.float64)
        if self.log_odds.size == 0:
            return out
        gx0, gy0, gx1, gy1 = self.bounds_cells()
        x0, y0, x1, y1 = max(bx0, gx0), max(by0, gy0), min(bx1, gx1), min(by1, gy1)
        if x0 >= x1 or y0 >= y1:
            return out
        lo = self.log_odds[y0 - gy0 : y1 - gy0, x0 - gx0 : x1 - gx0]
        ob = self.observed[y0 - gy0 : y1 - gy0, x0 - gx0 : x1 - gx0]
        sub = out[y0 - by0 : y1 - by0, x0 - bx0 : x1 - bx0]
        sub[ob] = probability(lo[ob])
        return out

    def observed_bounds(self) -> tuple[int, int, int, int] | None:
        """Tight (ix_min, iy_min, ix_end, iy_end) of the observed cells, or None if nothing observed."""
        if not self.observed.any():
            return None
        ys, xs = np.nonzero(self.observed)
        ox, oy = (int(v) for v in self.origin_cell)
        return ox + int(xs.min()), oy + int(ys.min()), ox + int(xs.max()) + 1, oy + int(ys.max()) + 1

    def nbytes(self) -> int:
        return int(self.log_odds.nbytes + self.observed.nbytes + self.origin_cell.nbytes)
