"""Occupancy maps scored against a ground-truth raster: coverage, accuracy of occupied cells, ghosting.

Everything is on one cell lattice (cell (i, j) covers [i res, (i + 1) res) x [j res, (j + 1) res)) in the
world frame. A map is read as its trinary ROS map would be (p > occupied_thresh occupied, p < free_thresh
free, else unknown).

What was observable is decided from the ground truth alone, never from the estimate: from every given
true sensor pose, rays across the camera's horizontal field of view (`RAY_STEP_RAD` apart, so that
neighbouring rays stay within a cell of each other out to 8 m) run through the truth raster up to the
sensor's range and stop at the first occupied cell, as the map's own scans do (`occupancy`): the free
cells whose centres lie in the polygon through the sensor and the rays' ends are the observable free
cells; the occupied cells that stop the rays are the observable surface.

- coverage: share of the observable free cells the map knows (free or occupied);
- free_precision: share of the map's free cells that are not occupied in truth;
- occupied_precision: share of the map's occupied cells within `tolerance_m` of a true occupied cell;
- occupied_recall: share of the observable surface cells within `tolerance_m` of a map occupied cell;
- ghost_share: share of the map's occupied cells farther than `ghost_m` from any true occupied cell
  (doubled walls, smeared obstacles, walls where there is floor).

Distances are between cell centres (Euclidean distance transform).
"""

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import distance_transform_edt

RAY_STEP_RAD = 0.005  # 4 cm between neighbouring rays at 8 m, less than a cell
SAMPLE_STEP_CELLS = 0.5  # points along a ray, in cells
_FILL_SHIFT = 8  # fractional bits of the polygon vertices handed to cv2.fillPoly
TOLERANCE_M = 0.1  # two 5 cm cells: discretisation plus a few centimetres of depth noise and pose error
GHOST_M = 0.2


@dataclass(frozen=True)
class Raster:
    """A boolean or float raster (rows = y, row 0 at the lowest y) on the lattice, element [0, 0] at cell
    `origin_cell` (ix, iy)."""

    data: np.ndarray
    origin_cell: tuple[int, int]

    def bounds(self) -> tuple[int, int, int, int]:
        ox, oy = self.origin_cell
        return ox, oy, ox + self.data.shape[1], oy + self.data.shape[0]


def crop(raster: Raster, bounds: tuple[int, int, int, int], fill: float | bool) -> np.ndarray:
    """`raster`'s values over the cell box `bounds` (ix0, iy0, ix1, iy1), `fill` outside it."""
    bx0, by0, bx1, by1 = bounds
    out = np.full((by1 - by0, bx1 - bx0), fill, dtype=raster.data.dtype)
    gx0, gy0, gx1, gy1 = raster.bounds()
    x0, y0, x1, y1 = max(bx0, gx0), max(by0, gy0), min(bx1, gx1), min(by1, gy1)
    if x0 < x1 and y0 < y1:
        out[y0 - by0 : y1 - by0, x0 - bx0 : x1 - bx0] = raster.data[y0 - gy0 : y1 - gy0, x0 - gx0 : x1 - gx0]
    return out


def observable(
    truth: Raster,
    resolution_m: float,
    sensor_xy: np.ndarray,
    heading_rad: np.ndarray,
    half_fov_rad: float,
    max_range_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(free, surface) boolean rasters on `truth`'s box: the cells a perfect planar sensor at the true
    poses `sensor_xy` (N, 2) facing `heading_rad` (N,) sees free, and the occupied cells that end its rays."""
    occ = truth.data
    h, w = occ.shape
    ox, oy = truth.origin_cell
    seen = np.zeros((h, w), dtype=np.uint8)
    surface = np.zeros((h, w), dtype=bool)
    n_rays = int(np.ceil(2.0 * half_fov_rad / RAY_STEP_RAD)) + 1
    offsets = np.linspace(-half_fov_rad, half_fov_rad, n_rays)
    steps = np.arange(0.0, max_range_m / resolution_m, SAMPLE_STEP_CELLS)  # distance in cells
    scale = float(1 << _FILL_SHIFT)
    for xy, heading in zip(np.asarray(sensor_xy, dtype=np.float64), np.asarray(heading_rad), strict=True):
        angle = heading + offsets
        start = xy / resolution_m - np.array([ox, oy])  # in cells of the raster
        dx, dy = np.cos(angle), np.sin(angle)
        px = start[0] + dx[:, None] * steps[None, :]  # (rays, samples)
        py = start[1] + dy[:, None] * steps[None, :]
        col, row = np.floor(px).astype(np.int64), np.floor(py).astype(np.int64)
        inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
        blocked = ~inside  # leaving the raster ends a ray like a wall
        blocked[inside] = occ[row[inside], col[inside]]
        stopped = blocked.any(axis=1)
        first = np.where(stopped, blocked.argmax(axis=1), len(steps) - 1)
        reach = steps[first]  # the first blocked sample, or the range
        # The seen area: the polygon through the sensor and the rays' ends (its occupied cells removed below).
        ends = np.column_stack([start[0] + dx * reach, start[1] + dy * reach])
        fan = np.rint((np.vstack([start, ends]) - 0.5) * scale).astype(np.int32)
        cv2.fillPoly(seen, [fan], 1, lineType=cv2.LINE_8, shift=_FILL_SHIFT)
        r_idx = np.flatnonzero(stopped & inside[np.arange(n_rays), first])
        surface[row[r_idx, first[r_idx]], col[r_idx, first[r_idx]]] = True
    return seen.astype(bool) & ~occ, surface


@dataclass(frozen=True)
class MapScore:
    coverage: float | None
    free_precision: float | None
    occupied_precision: float | None
    occupied_recall: float | None
    ghost_share: float | None
    known_cells: int
    occupied_cells: int
    observable_free_cells: int

    def as_dict(self) -> dict[str, float | int | None]:
        return dict(vars(self))


def _share(part: int, whole: int) -> float | None:
    return part / whole if whole else None


def score_map(
    prob: Raster,
    truth: Raster,
    observable_free: np.ndarray,
    observable_surface: np.ndarray,
    resolution_m: float,
    occupied_thresh: float,
    free_thresh: float,
    p_unknown: float,
    tolerance_m: float = TOLERANCE_M,
    ghost_m: float = GHOST_M,
) -> MapScore:
    """Score a probability map (`p_unknown` = unobserved) against the truth (module docstring).
    `observable_free` and `observable_surface` are on `truth`'s box."""
    ex0, ey0, ex1, ey1 = prob.bounds()
    tx0, ty0, tx1, ty1 = truth.bounds()
    box = (min(ex0, tx0), min(ey0, ty0), max(ex1, tx1), max(ey1, ty1))  # estimates may stray outside
    p = crop(prob, box, p_unknown)
    known = p != p_unknown
    occ = known & (p > occupied_thresh)
    free = known & (p < free_thresh)
    true_occ = crop(truth, box, False)
    obs_free = crop(Raster(observable_free, truth.origin_cell), box, False)
    obs_surface = crop(Raster(observable_surface, truth.origin_cell), box, False)
    to_truth_m = distance_transform_edt(~true_occ) * resolution_m if true_occ.any() else np.full(p.shape, np.inf)
    to_map_m = distance_transform_edt(~occ) * resolution_m if occ.any() else np.full(p.shape, np.inf)
    n_occ = int(occ.sum())
    n_free = int(free.sum())
    n_obs = int(obs_free.sum())
    return MapScore(
        coverage=_share(int((obs_free & (occ | free)).sum()), n_obs),
        free_precision=_share(int((free & ~true_occ).sum()), n_free),
        occupied_precision=_share(int((occ & (to_truth_m <= tolerance_m)).sum()), n_occ),
        occupied_recall=_share(int((obs_surface & (to_map_m <= tolerance_m)).sum()), int(obs_surface.sum())),
        ghost_share=_share(int((occ & (to_truth_m > ghost_m)).sum()), n_occ),
        known_cells=int((occ | free).sum()),
        occupied_cells=n_occ,
        observable_free_cells=n_obs,
    )
