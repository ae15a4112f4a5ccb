"""Multi-agent map merging: the paper's Algorithm 1 (eq. 9-11) and the 2D frame change of eq. 8.

Grids enter as probability arrays of one geometry (`grid.info <- grid_1.info`), with `p_unknown` marking
cells without observation. A cell's valid set V_i holds the agents whose value differs from `p_unknown`;
the merged value is the equal-weight mean over V_i (w = 1 / |V_i|), or `p_unknown` when V_i is empty.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from simulator.slam.map_io import OccupancyMap, map_from_probability
from simulator.slam.occupancy import OccupancyGrid


def merge_probability_grids(grids: Sequence[np.ndarray], p_unknown: float = -1.0) -> np.ndarray:
    """Algorithm 1 over K probability arrays of one shape, vectorised over cells."""
    if len(grids) == 0:
        raise ValueError("merge_probability_grids needs at least one grid")
    shape = np.shape(grids[0])
    for k, g in enumerate(grids):
        if np.shape(g) != shape:
            raise ValueError(f"grid {k} has shape {np.shape(g)}, grid 0 has {shape}")
    stack = np.stack([np.asarray(g, dtype=np.float64) for g in grids])
    valid = stack != p_unknown  # V_i membership, per agent and cell
    count = valid.sum(axis=0)  # |V_i|
    total = np.where(valid, stack, 0.0).sum(axis=0)
    out = np.full(shape, p_unknown, dtype=np.float64)
    has = count > 0
    out[has] = total[has] / count[has]  # sum over V_i of (1 / |V_i|) * p_k(i)
    return out


def union_bounds(grids: Sequence[OccupancyGrid]) -> tuple[int, int, int, int] | None:
    """The smallest cell box (ix_min, iy_min, ix_end, iy_end) holding every grid's observed cells."""
    boxes = [b for b in (g.observed_bounds() for g in grids) if b is not None]
    if not boxes:
        return None
    return (
        min(b[0] for b in boxes),
        min(b[1] for b in boxes),
        max(b[2] for b in boxes),
        max(b[3] for b in boxes),
    )


def fuse_grids(
    grids: Sequence[OccupancyGrid], p_unknown: float = -1.0
) -> tuple[np.ndarray, tuple[int, int, int, int] | None]:
    """Merge log-odds grids already expressed in the global frame (same resolution, same lattice).

    Returns the merged probability array (row 0 = lowest y) and its cell box, or an empty array and None
    when no grid has an observed cell."""
    if not grids:
        return np.zeros((0, 0)), None
    res = {g.resolution_m for g in grids}
    if len(res) != 1:
        raise ValueError(f"grids must share one resolution, got {sorted(res)}")
    box = union_bounds(grids)
    if box is None:
        return np.zeros((0, 0)), None
    arrays = [g.probability_grid(p_unknown, box) for g in grids]
    return merge_probability_grids(arrays, p_unknown), box


def transform_grid_2d(
    prob: np.ndarray,
    resolution_m: float,
    origin_xy: tuple[float, float],
    theta_rad: float,
    t_xy: tuple[float, float],
    p_unknown: float = -1.0,
) -> tuple[np.ndarray, tuple[float, float]]:
    """Eq. 8: resample a local probability grid into the global frame G = R(theta) L + t.

    `prob` rows are y (row 0 = lowest y) with lower-left corner `origin_xy` in L. Returns the grid on the
    G lattice (same resolution) and its lower-left corner in G; nearest-neighbour, `p_unknown` outside."""
    h, w = prob.shape
    c, s = np.cos(theta_rad), np.sin(theta_rad)
    ox, oy = origin_xy
    corners = np.array(
        [
            [ox, oy],
            [ox + w * resolution_m, oy],
            [ox, oy + h * resolution_m],
            [ox + w * resolution_m, oy + h * resolution_m],
        ]
    )
    rot = np.array([[c, -s], [s, c]])
    g_corners = corners @ rot.T + np.asarray(t_xy)
    gx0 = np.floor(g_corners[:, 0].min() / resolution_m).astype(int)
    gy0 = np.floor(g_corners[:, 1].min() / resolution_m).astype(int)
    gx1 = np.ceil(g_corners[:, 0].max() / resolution_m).astype(int)
    gy1 = np.ceil(g_corners[:, 1].max() / resolution_m).astype(int)
    iy, ix = np.mgrid[gy0:gy1, gx0:gx1]
    gx = (ix + 0.5) * resolution_m - t_xy[0]
    gy = (iy + 0.5) * resolution_m - t_xy[1]
    lx = c * gx + s * gy  # R^T (g - t)
    ly = -s * gx + c * gy
    col = np.floor((lx - ox) / resolution_m).astype(int)
    row = np.floor((ly - oy) / resolution_m).astype(int)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    out = np.full(ix.shape, p_unknown, dtype=np.float64)
    out[inside] = prob[row[inside], col[inside]]
    return out, (gx0 * resolution_m, gy0 * resolution_m)


@dataclass
class FusedMap:
    """A probability grid in the global frame (fused or one agent's), ready for `map_io.write_map`."""

    prob: np.ndarray  # rows = y (row 0 lowest), p_unknown where no agent observed
    origin_xy: tuple[float, float]  # lower-left corner in the global frame
    resolution_m: float

    def to_map(self, p_unknown: float = -1.0) -> OccupancyMap:
        return map_from_probability(self.prob, self.resolution_m, self.origin_xy, p_unknown)
