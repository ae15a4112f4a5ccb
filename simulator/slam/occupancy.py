"""2D log-odds occupancy grid (paper eq. 5-7) fed by RGB-D depth images.

The grid lives on the fixed lattice of cells `[i * res, (i + 1) * res)` of its frame (the floor plane x-y
of a z-up frame), so grids of the same resolution line up cell for cell whatever area they cover; the
array grows on demand. Cells start at the prior L_0 and are "unknown" until a ray touches them.

One keyframe is one observation z_t. For each ray from the sensor (its x-y position) to a depth point
in the height band, at horizontal range r, every cell the segment [0, r + delta] passes through is
classified by eq. 7 on its centre distance d_i: occupied if |r - d_i| < delta, free if d_i < r - delta,
otherwise not updated (l_prior - L_0 = 0). Rays whose endpoints fall in one cell are cast once (to the
first of them), which keeps a VGA depth image within a few milliseconds. The cell holding the endpoint
is always occupied (already true under eq. 7 whenever delta >= res / sqrt(2)). A cell updated by several
rays of one keyframe is updated once, occupied winning over free; then eq. 6 adds L_inv - L_0 and the
result is clamped. The segment's cells are found exactly at its grid-line crossings (no sampling).
"""

import logging
from dataclasses import dataclass

import numpy as np

logger = logging.getLogger(__name__)

_GROW_CELLS = 64  # pad the array by this many cells when it has to grow


@dataclass(frozen=True)
class InverseSensorModel:
    """Eq. 7's parameters (log-odds) and the clamping bounds."""

    l_occ: float = 0.85
    l_free: float = -0.4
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
    sensor_xy: np.ndarray, directions: np.ndarray, lengths: np.ndarray, resolution_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Cells (M, 2) int64 (ix, iy) crossed by the segments sensor + t * dir, t in [0, length], and the
    index (M,) of the ray each belongs to. Exact: the start cell, plus the cell entered at every grid-line
    crossing (a crossing through a cell corner counts on both axes); a cell may appear more than once."""
    res = resolution_m
    cells_out = []
    rays_out = []
    n_rays = len(lengths)
    start = np.floor(sensor_xy / res).astype(np.int64)
    cells_out.append(np.broadcast_to(start, (n_rays, 2)))
    rays_out.append(np.arange(n_rays))
    for axis in (0, 1):
        other = 1 - axis
        d = directions[:, axis]
        s = sensor_xy[axis]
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
        # a hair beyond it (with a direction of 1e-92 far beyond): it is at the end
        t = np.clip((k * res - s) / d[ray], 0.0, lengths[ray])
        # the other coordinate just past the crossing, so a crossing through a corner enters the diagonal cell
        o = np.floor((sensor_xy[other] + directions[ray, other] * (t + 1e-9)) / res).astype(np.int64)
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
    def integrate_rays(self, sensor_xy: np.ndarray, endpoints_xy: np.ndarray) -> int:
        """One observation: rays from `sensor_xy` (2,) to `endpoints_xy` (R, 2). Returns cells updated."""
        m = self.model
        res = self.resolution_m
        sensor_xy = np.asarray(sensor_xy, dtype=np.float64)
        endpoints_xy = np.asarray(endpoints_xy, dtype=np.float64).reshape(-1, 2)
        diff = endpoints_xy - sensor_xy
        r = np.hypot(diff[:, 0], diff[:, 1])
        keep = r > 1e-9
        if not np.any(keep):
            return 0
        diff, r, endpoints_xy = diff[keep], r[keep], endpoints_xy[keep]
        # Rays ending in the same cell are cast once (to the first such endpoint): they cross the same cells.
        end_cells = np.floor(endpoints_xy / res).astype(np.int64)
        e_lo = end_cells.min(axis=0)
        e_key = (end_cells[:, 0] - e_lo[0]) * (int(end_cells[:, 1].max() - e_lo[1]) + 1) + (end_cells[:, 1] - e_lo[1])
        _, first = np.unique(e_key, return_index=True)
        first.sort()
        diff, r, end_cells = diff[first], r[first], end_cells[first]
        directions = diff / r[:, None]
        cells, ray = traversed_cells(sensor_xy, directions, r + m.delta_m, res)
        d = np.hypot((cells[:, 0] + 0.5) * res - sensor_xy[0], (cells[:, 1] + 0.5) * res - sensor_xy[1])
        rr = r[ray]
        occ = np.abs(rr - d) < m.delta_m
        free = d < rr - m.delta_m
        # Every crossed cell lies in the box of the segments' ends (one cell of margin against rounding).
        far = sensor_xy + directions * (r + m.delta_m)[:, None]
        lo_xy = np.floor(np.minimum(far.min(axis=0), sensor_xy) / res).astype(np.int64) - 1
        hi_xy = np.floor(np.maximum(far.max(axis=0), sensor_xy) / res).astype(np.int64) + 2
        self._ensure(int(lo_xy[0]), int(lo_xy[1]), int(hi_xy[0]), int(hi_xy[1]))
        ox, oy = (int(v) for v in self.origin_cell)
        # Scratch over the touched box: 1 = free, 2 = occupied (written last, so it wins).
        bw, bh = int(hi_xy[0] - lo_xy[0]), int(hi_xy[1] - lo_xy[1])
        flat = (cells[:, 1] - lo_xy[1]) * bw + (cells[:, 0] - lo_xy[0])
        scratch = np.zeros(bh * bw, dtype=np.int8)
        scratch[flat[free]] = 1
        scratch[flat[occ]] = 2
        scratch[(end_cells[:, 1] - lo_xy[1]) * bw + (end_cells[:, 0] - lo_xy[0])] = 2
        y0, x0 = int(lo_xy[1]) - oy, int(lo_xy[0]) - ox
        view = self.log_odds[y0 : y0 + bh, x0 : x0 + bw]
        seen = self.observed[y0 : y0 + bh, x0 : x0 + bw]
        scratch2 = scratch.reshape(bh, bw)
        occ_mask = scratch2 == 2
        free_mask = scratch2 == 1
        view[occ_mask] = np.clip(view[occ_mask] + np.float32(m.l_occ - m.l_prior), m.l_min, m.l_max)
        view[free_mask] = np.clip(view[free_mask] + np.float32(m.l_free - m.l_prior), m.l_min, m.l_max)
        seen |= occ_mask | free_mask
        return int(np.count_nonzero(occ_mask) + np.count_nonzero(free_mask))

    def integrate_points(
        self, points_world: np.ndarray, sensor_world: np.ndarray, z_min_m: float, z_max_m: float, max_range_m: float
    ) -> int:
        """Points (N, 3) in this grid's z-up frame seen from `sensor_world` (3,): keep the height band
        and the range, drop z, cast rays. Returns cells updated."""
        pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        s = np.asarray(sensor_world, dtype=np.float64)
        band = (pts[:, 2] >= z_min_m) & (pts[:, 2] <= z_max_m)
        dist = np.linalg.norm(pts - s, axis=1)
        pts = pts[band & (dist <= max_range_m)]
        if len(pts) == 0:
            return 0
        return self.integrate_rays(s[:2], pts[:, :2])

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


def depth_points_cam(
    depth_m: np.ndarray,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    stride: int,
    min_depth_m: float,
    max_depth_m: float,
) -> np.ndarray:
    """Every `stride`-th row and column of a depth image with a reading in [min, max] -> points (N, 3)
    in the camera frame (x right, y down, z forward), float32."""
    v, u = np.mgrid[0 : depth_m.shape[0] : stride, 0 : depth_m.shape[1] : stride]
    z = depth_m[v, u].astype(np.float64)
    ok = (z > min_depth_m) & (z <= max_depth_m) & np.isfinite(z)
    z = z[ok]
    x = (u[ok] - cx) * z / fx
    y = (v[ok] - cy) * z / fy
    return np.stack([x, y, z], axis=1).astype(np.float32)
