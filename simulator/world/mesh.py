"""Triangle meshes with texture coordinates for the scene's primitives (walls, boxes, cylinders, ...).

Each body is a set of parametric surfaces p(s, t), (s, t) in [0, 1]^2, oriented so that
dp/ds x dp/dt points outwards (that side is front-facing for the renderer). Every surface gets its own
rectangle of one texture atlas, sized by its physical extent times the texture resolution, so a
texture pixel covers the same area everywhere and no two surfaces share texture content.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

ATLAS_PAD_PX = 2
MAX_REGION_PX = 4096

PointFn = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (s, t) arrays -> (N, 3) points


@dataclass(frozen=True)
class Surface:
    """A parametric patch: `point(s, t)`, its physical size for texturing and its tessellation."""

    point: PointFn
    normal: PointFn
    size_m: tuple[float, float]  # extent along s and t, for the texture resolution
    cells: tuple[int, int]  # tessellation (along s, along t)


@dataclass
class Mesh:
    """Flat arrays in the layout pybullet's `createVisualShape(GEOM_MESH, ...)` takes."""

    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    uvs: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    indices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def n_triangles(self) -> int:
        return len(self.indices) // 3


@dataclass(frozen=True)
class Atlas:
    """Texture atlas layout: image size and one (x, y, w, h) pixel rectangle per surface (rows down)."""

    width_px: int
    height_px: int
    regions: list[tuple[int, int, int, int]]


def _cells_for(length_m: float, tile_m: float) -> int:
    return max(1, math.ceil(length_m / tile_m - 1e-9))


def flat_face(origin: np.ndarray, u_axis: np.ndarray, v_axis: np.ndarray, tile_m: float) -> Surface:
    """The parallelogram origin + s*u + t*v; its front side faces u x v."""
    o, u, v = (np.asarray(a, dtype=np.float64) for a in (origin, u_axis, v_axis))
    n = np.cross(u, v)
    n = n / np.linalg.norm(n)
    lu, lv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
    return Surface(
        point=lambda s, t: o + s[:, None] * u + t[:, None] * v,
        normal=lambda s, t: np.broadcast_to(n, (len(s), 3)),
        size_m=(lu, lv),
        cells=(_cells_for(lu, tile_m), _cells_for(lv, tile_m)),
    )


def box_surfaces(
    center: tuple[float, float, float],
    size: tuple[float, float, float],
    yaw_rad: float,
    tile_m: float,
    bottom: bool = False,
) -> list[Surface]:
    """The faces of a yawed box (centre of the box, full sizes along its own x, y, z)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    ex = np.array([c, s, 0.0]) * size[0]
    ey = np.array([-s, c, 0.0]) * size[1]
    ez = np.array([0.0, 0.0, size[2]])
    o = np.asarray(center, dtype=np.float64) - (ex + ey + ez) / 2.0
    faces = [
        flat_face(o, ex, ez, tile_m),  # -y side
        flat_face(o + ex, ey, ez, tile_m),  # +x side
        flat_face(o + ex + ey, -ex, ez, tile_m),  # +y side
        flat_face(o + ey, -ey, ez, tile_m),  # -x side
        flat_face(o + ez, ex, ey, tile_m),  # top
    ]
    if bottom:
        faces.append(flat_face(o + ey, ex, -ey, tile_m))
    return faces


def wall_surfaces(
    a: tuple[float, float],
    b: tuple[float, float],
    height: float,
    thickness: float,
    tile_m: float,
    one_sided: bool = False,
) -> list[Surface]:
    """A wall from a to b; with `one_sided`, only the face on the left of a->b (and the top)."""
    length = math.dist(a, b)
    yaw = math.atan2(b[1] - a[1], b[0] - a[0])
    centre = ((a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0, height / 2.0)
    faces = box_surfaces(centre, (length, thickness, height), yaw, tile_m)
    if one_sided:
        return [faces[2], faces[4]]  # +y side of the wall's own frame = left of a->b
    return faces


def cylinder_surfaces(
    center: tuple[float, float], radius: float, height: float, segments: int, tile_m: float
) -> list[Surface]:
    cx, cy = center
    tau = 2.0 * math.pi

    def side(s: np.ndarray, t: np.ndarray) -> np.ndarray:
        return np.stack([cx + radius * np.cos(tau * s), cy + radius * np.sin(tau * s), height * t], axis=1)

    def side_n(s: np.ndarray, t: np.ndarray) -> np.ndarray:
        return np.stack([np.cos(tau * s), np.sin(tau * s), np.zeros_like(s)], axis=1)

    def cap(s: np.ndarray, t: np.ndarray) -> np.ndarray:  # clockwise in s so the cap faces up
        r = radius * t
        return np.stack([cx + r * np.cos(-tau * s), cy + r * np.sin(-tau * s), np.full_like(s, height)], axis=1)

    def cap_n(s: np.ndarray, t: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.array([0.0, 0.0, 1.0]), (len(s), 3))

    return [
        Surface(side, side_n, (tau * radius, height), (segments, _cells_for(height, tile_m))),
        Surface(cap, cap_n, (2 * radius, 2 * radius), (segments, 1)),
    ]


def sphere_surfaces(center: tuple[float, float, float], radius: float, segments: int) -> list[Surface]:
    c = np.asarray(center, dtype=np.float64)

    def unit(s: np.ndarray, t: np.ndarray) -> np.ndarray:
        lam, phi = 2.0 * math.pi * s, math.pi * (t - 0.5)
        return np.stack([np.cos(phi) * np.cos(lam), np.cos(phi) * np.sin(lam), np.sin(phi)], axis=1)

    return [
        Surface(
            lambda s, t: c + radius * unit(s, t),
            unit,
            (2.0 * math.pi * radius, math.pi * radius),
            (segments, max(3, segments // 2)),
        )
    ]


def layout_atlas(surfaces: list[Surface], px_per_m: float) -> Atlas:
    """Shelf-pack one rectangle per surface (tallest first) into an atlas about as wide as tall."""
    sizes = [
        (
            int(min(MAX_REGION_PX, max(4, round(w * px_per_m)))),
            int(min(MAX_REGION_PX, max(4, round(h * px_per_m)))),
        )
        for w, h in (srf.size_m for srf in surfaces)
    ]
    total = sum((w + ATLAS_PAD_PX) * (h + ATLAS_PAD_PX) for w, h in sizes)
    width = max(max(w for w, _ in sizes) + ATLAS_PAD_PX, math.ceil(math.sqrt(total)))
    order = sorted(range(len(sizes)), key=lambda i: (-sizes[i][1], i))
    regions: list[tuple[int, int, int, int]] = [(0, 0, 0, 0)] * len(sizes)
    x = y = shelf_h = 0
    for i in order:
        w, h = sizes[i]
        if x + w + ATLAS_PAD_PX > width:
            x, y, shelf_h = 0, y + shelf_h, 0
        regions[i] = (x + ATLAS_PAD_PX, y + ATLAS_PAD_PX, w, h)
        x += w + ATLAS_PAD_PX
        shelf_h = max(shelf_h, h + ATLAS_PAD_PX)
    height = y + shelf_h + ATLAS_PAD_PX
    return Atlas(int(width + ATLAS_PAD_PX), int(height), regions)


def build_mesh(surfaces: list[Surface], atlas: Atlas) -> Mesh:
    """Tessellate every surface; its (s, t) map into its atlas rectangle (t = 0 at the region's bottom).

    Texture v runs upwards from the bottom row of the image (the renderer's convention), so image row
    r holds v = 1 - r / height.
    """
    verts, norms, uvs, idx = [], [], [], []
    base = 0
    for srf, (x0, y0, w, h) in zip(surfaces, atlas.regions, strict=True):
        nu, nv = srf.cells
        s1, t1 = np.linspace(0.0, 1.0, nu + 1), np.linspace(0.0, 1.0, nv + 1)
        s, t = (a.ravel() for a in np.meshgrid(s1, t1, indexing="xy"))  # row-major: t outer, s inner
        verts.append(srf.point(s, t))
        norms.append(srf.normal(s, t))
        col = x0 + 0.5 + s * (w - 1.0)
        row = y0 + 0.5 + (1.0 - t) * (h - 1.0)
        uvs.append(np.stack([col / atlas.width_px, 1.0 - row / atlas.height_px], axis=1))
        j, i = np.meshgrid(np.arange(nv), np.arange(nu), indexing="ij")
        v00 = base + j * (nu + 1) + i
        v10, v01 = v00 + 1, v00 + (nu + 1)
        v11 = v01 + 1
        tris = np.stack([v00, v10, v11, v00, v11, v01], axis=-1).reshape(-1)
        idx.append(tris)
        base += (nu + 1) * (nv + 1)
    return Mesh(
        vertices=np.concatenate(verts),
        normals=np.concatenate(norms),
        uvs=np.concatenate(uvs),
        indices=np.concatenate(idx).astype(np.int64),
    )
