"""The ground-truth occupancy raster of a scene, from its spec: what a perfect 2-D map would hold.

A cell of the raster (the same lattice as the SLAM grids: cell (i, j) covers [i res, (i + 1) res) x
[j res, (j + 1) res) of the world frame) is occupied when the footprint of any element whose vertical
extent meets the obstacle band [z_min, z_max] overlaps it: walls (outer walls included), boxes,
cylinders, spheres (their widest cross-section inside the band), display boards (panel and legs, each
by its own height range). Overlap is decided on a 5 x 5 grid of sample points per cell (1 cm apart at
5 cm cells, finer than the thinnest element, the 4 cm board panels and legs). The floor and anything
wholly above or below the band are not obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simulator.world.scene_spec import SceneSpec

SAMPLES_PER_CELL = 5  # per axis
_LEG_M = 0.04  # board legs, as scene_build draws them


@dataclass(frozen=True)
class TruthRaster:
    """Occupied cells (rows = y, row 0 at the lowest y) and the lattice index of element [0, 0]."""

    occupied: np.ndarray  # (H, W) bool
    floor: np.ndarray  # (H, W) bool: the cell's centre lies on the scene's floor
    origin_cell: tuple[int, int]  # (ix, iy) of occupied[0, 0]
    resolution_m: float

    @property
    def origin_xy(self) -> tuple[float, float]:
        return (self.origin_cell[0] * self.resolution_m, self.origin_cell[1] * self.resolution_m)


@dataclass(frozen=True)
class _Rect:
    centre: tuple[float, float]
    half: tuple[float, float]
    yaw_rad: float


@dataclass(frozen=True)
class _Disc:
    centre: tuple[float, float]
    radius: float


def _meets(bottom: float, top: float, z_min: float, z_max: float) -> bool:
    return bottom <= z_max and top >= z_min


def footprints(spec: SceneSpec, z_min_m: float, z_max_m: float) -> list[_Rect | _Disc]:
    """The footprints of the elements that reach into the band [z_min, z_max]."""
    out: list[_Rect | _Disc] = []
    for w in spec.all_walls():
        if _meets(0.0, w.height_m or spec.wall_height_m, z_min_m, z_max_m):
            (ax, ay), (bx, by) = w.from_m, w.to_m
            half = (math.dist(w.from_m, w.to_m) / 2.0, (w.thickness_m or spec.wall_thickness_m) / 2.0)
            out.append(_Rect(((ax + bx) / 2.0, (ay + by) / 2.0), half, math.atan2(by - ay, bx - ax)))
    for b in spec.boxes:
        if _meets(b.elevation_m, b.elevation_m + b.size_m[2], z_min_m, z_max_m):
            out.append(_Rect(b.center_m, (b.size_m[0] / 2.0, b.size_m[1] / 2.0), math.radians(b.yaw_deg)))
    for c in spec.cylinders:
        if _meets(0.0, c.height_m, z_min_m, z_max_m):
            out.append(_Disc(c.center_m, c.radius_m))
    for s in spec.spheres:
        dz = max(z_min_m - s.center_m[2], s.center_m[2] - z_max_m, 0.0)  # from the centre to the band
        if dz < s.radius_m:
            out.append(_Disc((s.center_m[0], s.center_m[1]), math.sqrt(s.radius_m**2 - dz**2)))
    for board in spec.boards:
        yaw = math.radians(board.yaw_deg)
        if _meets(board.bottom_m, board.bottom_m + board.height_m, z_min_m, z_max_m):
            out.append(_Rect(board.center_m, (board.thickness_m / 2.0, board.width_m / 2.0), yaw))
        if board.bottom_m > 0.0 and _meets(0.0, board.bottom_m, z_min_m, z_max_m):
            offset = board.width_m / 2.0 - _LEG_M
            for side in (-1.0, 1.0):
                centre = (
                    board.center_m[0] - side * offset * math.sin(yaw),
                    board.center_m[1] + side * offset * math.cos(yaw),
                )
                out.append(_Rect(centre, (_LEG_M / 2.0, _LEG_M / 2.0), yaw))
    return out


def _bounding_radius(shape: _Rect | _Disc) -> float:
    return shape.radius if isinstance(shape, _Disc) else math.hypot(*shape.half)


def _inside(shape: _Rect | _Disc, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    dx, dy = x - shape.centre[0], y - shape.centre[1]
    if isinstance(shape, _Disc):
        return dx * dx + dy * dy <= shape.radius**2
    c, s = math.cos(shape.yaw_rad), math.sin(shape.yaw_rad)
    return (np.abs(c * dx + s * dy) <= shape.half[0]) & (np.abs(-s * dx + c * dy) <= shape.half[1])


def truth_raster(spec: SceneSpec, resolution_m: float, z_min_m: float, z_max_m: float) -> TruthRaster:
    """The scene's occupied cells in the band, over the floor plus one wall thickness and a cell of margin."""
    res = resolution_m
    margin = spec.wall_thickness_m + res
    hx, hy = spec.size_m[0] / 2.0 + margin, spec.size_m[1] / 2.0 + margin
    ix0, iy0 = math.floor(-hx / res), math.floor(-hy / res)
    ix1, iy1 = math.ceil(hx / res), math.ceil(hy / res)
    occupied = np.zeros((iy1 - iy0, ix1 - ix0), dtype=bool)
    offsets = (np.arange(SAMPLES_PER_CELL) + 0.5) / SAMPLES_PER_CELL  # sample points inside a cell
    for shape in footprints(spec, z_min_m, z_max_m):
        reach = _bounding_radius(shape)
        cx, cy = shape.centre
        bx0 = max(math.floor((cx - reach) / res), ix0)
        by0 = max(math.floor((cy - reach) / res), iy0)
        bx1 = min(math.floor((cx + reach) / res) + 1, ix1)
        by1 = min(math.floor((cy + reach) / res) + 1, iy1)
        if bx0 >= bx1 or by0 >= by1:
            continue
        xs = ((np.arange(bx0, bx1)[:, None] + offsets[None, :]) * res).ravel()  # (cells x samples)
        ys = ((np.arange(by0, by1)[:, None] + offsets[None, :]) * res).ravel()
        hit = _inside(shape, xs[None, :], ys[:, None])  # (ny * S, nx * S)
        s = SAMPLES_PER_CELL
        cells = hit.reshape(by1 - by0, s, bx1 - bx0, s).any(axis=(1, 3))
        occupied[by0 - iy0 : by1 - iy0, bx0 - ix0 : bx1 - ix0] |= cells
    centre_x = (np.arange(ix0, ix1) + 0.5) * res
    centre_y = (np.arange(iy0, iy1) + 0.5) * res
    floor = (np.abs(centre_y)[:, None] < spec.size_m[1] / 2.0) & (np.abs(centre_x)[None, :] < spec.size_m[0] / 2.0)
    return TruthRaster(occupied, floor, (ix0, iy0), res)
