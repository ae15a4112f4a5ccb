"""Turn a `SceneSpec` into textured pybullet bodies (visual shapes only: nothing here collides).

`scene_elements` is pure geometry (meshes, atlases, texture files) and runs without pybullet, so the
parent process can generate every texture once before the renderer processes start; `build_scene`
loads them into one pybullet client.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

from simulator.rng import derived_seed
from simulator.world.mesh import (
    Mesh,
    Surface,
    box_surfaces,
    build_mesh,
    cylinder_surfaces,
    flat_face,
    layout_atlas,
    sphere_surfaces,
    wall_surfaces,
)
from simulator.world.scene_spec import BoardSpec, SceneSpec
from simulator.world.textures import TextureStyle, texture_path

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Element:
    """One body of the scene: its mesh and the texture file its atlas coordinates refer to."""

    name: str
    mesh: Mesh
    texture: Path


@dataclass(frozen=True)
class BuiltScene:
    body_ids: list[int]
    n_triangles: int


def _element(spec: SceneSpec, name: str, surfaces: list[Surface], style: TextureStyle, px_per_m: float) -> Element:
    atlas = layout_atlas(surfaces, px_per_m)
    seed = derived_seed(spec.texture_seed, spec.name, name)
    tex = texture_path(style, atlas.width_px, atlas.height_px, seed, px_per_m)
    return Element(name, build_mesh(surfaces, atlas), tex)


def scene_elements(spec: SceneSpec) -> list[Element]:
    """Every body of the scene, textures generated (or found in the cache), in drawing order.

    TinyRenderer depth-tests before it shades, so likely occluders come first: objects, inner walls,
    outer walls, and the floor last (about 5 % faster than the reverse in the basic scene).
    """
    tile, ppm = spec.tile_m, spec.texture_px_per_m
    sx, sy = spec.size_m
    out = [
        _element(
            spec,
            "floor",
            [flat_face(np.array([-sx / 2, -sy / 2, 0.0]), np.array([sx, 0, 0]), np.array([0, sy, 0]), tile)],
            TextureStyle.FLOOR,
            spec.floor_px_per_m,
        )
    ]
    if spec.ceiling:
        z = spec.wall_height_m
        ceiling = flat_face(np.array([-sx / 2, sy / 2, z]), np.array([sx, 0, 0]), np.array([0, -sy, 0]), tile)
        out.append(_element(spec, "ceiling", [ceiling], TextureStyle.WALL, spec.floor_px_per_m))
    n_inner = len(spec.walls)
    for i, wall in enumerate(spec.all_walls()):
        height = wall.height_m or spec.wall_height_m
        thickness = wall.thickness_m or spec.wall_thickness_m
        outer = i >= n_inner
        surfaces = wall_surfaces(wall.from_m, wall.to_m, height, thickness, tile, one_sided=outer)
        name = f"outer_wall{i - n_inner}" if outer else f"wall{i}"
        out.append(_element(spec, name, surfaces, TextureStyle.WALL, ppm))
    for i, box in enumerate(spec.boxes):
        centre = (box.center_m[0], box.center_m[1], box.elevation_m + box.size_m[2] / 2.0)
        surfaces = box_surfaces(centre, box.size_m, math.radians(box.yaw_deg), tile, bottom=box.elevation_m > 0)
        out.append(_element(spec, f"box{i}", surfaces, TextureStyle.OBJECT, ppm))
    for i, cyl in enumerate(spec.cylinders):
        surfaces = cylinder_surfaces(cyl.center_m, cyl.radius_m, cyl.height_m, cyl.segments, tile)
        out.append(_element(spec, f"cylinder{i}", surfaces, TextureStyle.OBJECT, ppm))
    for i, sph in enumerate(spec.spheres):
        out.append(
            _element(
                spec,
                f"sphere{i}",
                sphere_surfaces(sph.center_m, sph.radius_m, sph.segments),
                TextureStyle.OBJECT,
                ppm,
            )
        )
    for i, board in enumerate(spec.boards):
        out.append(_element(spec, f"board{i}", _board_surfaces(board, tile), TextureStyle.POSTER, ppm))
    rank = {"board": 0, "box": 0, "cylinder": 0, "sphere": 0, "wall": 1, "outer_wall": 2, "ceiling": 3, "floor": 4}
    return sorted(out, key=lambda el: rank[el.name.rstrip("0123456789")])


def _board_surfaces(b: BoardSpec, tile: float) -> list[Surface]:
    """Panel plus two legs; the panel spans the board's local y, its faces look along local +-x."""
    yaw = math.radians(b.yaw_deg)
    cx, cy = b.center_m
    panel_z = b.bottom_m + b.height_m / 2.0
    surfaces = box_surfaces((cx, cy, panel_z), (b.thickness_m, b.width_m, b.height_m), yaw, tile, bottom=True)
    if b.bottom_m > 0.0:
        leg = 0.04
        offset = b.width_m / 2.0 - leg
        for side in (-1.0, 1.0):
            lx = cx - side * offset * math.sin(yaw)
            ly = cy + side * offset * math.cos(yaw)
            surfaces += box_surfaces((lx, ly, b.bottom_m / 2.0), (leg, leg, b.bottom_m), yaw, tile)
    return surfaces


def build_scene(client: int, spec: SceneSpec) -> BuiltScene:
    """Create the scene's bodies in one pybullet client (static, visual only)."""
    bodies, n_tri = [], 0
    for el in scene_elements(spec):
        mesh = el.mesh
        shape = pb.createVisualShape(
            pb.GEOM_MESH,
            vertices=mesh.vertices.tolist(),
            indices=mesh.indices.tolist(),
            uvs=mesh.uvs.tolist(),
            normals=mesh.normals.tolist(),
            physicsClientId=client,
        )
        body = pb.createMultiBody(baseMass=0.0, baseVisualShapeIndex=shape, physicsClientId=client)
        tex = pb.loadTexture(str(el.texture), physicsClientId=client)
        pb.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1], physicsClientId=client)
        bodies.append(body)
        n_tri += mesh.n_triangles
    log.debug("scene %s: %d bodies, %d triangles", spec.name, len(bodies), n_tri)
    return BuiltScene(bodies, n_tri)
