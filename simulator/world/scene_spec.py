"""Scene descriptions as data: the YAML schema of `scenarios/worlds/<scene>.yaml` and its loader.

World frame: z up, the floor at z = 0, the origin at the centre of the `size_m` rectangle. Every
element gets its own procedural texture, seeded by the scene's `texture_seed` and the element's place
in the file, so that walls look different from each other (places stay distinguishable).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from simulator.config_errors import validated
from simulator.errors import ConfigError
from simulator.input_files import read_yaml
from simulator.paths import PROJECT_ROOT, resolve_input_path

WORLDS_DIR = PROJECT_ROOT / "scenarios" / "worlds"

Pos = Annotated[float, Field(gt=0)]
Point2 = tuple[float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class WallSpec(_Strict):
    """A straight wall segment standing on the floor."""

    from_m: Point2
    to_m: Point2
    height_m: Pos | None = None  # default: the scene's wall_height_m
    thickness_m: Pos | None = None  # default: the scene's wall_thickness_m


class BoxSpec(_Strict):
    center_m: Point2  # [m] (x, y) of the footprint centre; the box stands on the floor
    size_m: tuple[Pos, Pos, Pos]  # [m] (length x, width y, height z) before the yaw
    yaw_deg: float = 0.0
    elevation_m: float = Field(0.0, ge=0.0)  # [m] bottom face above the floor


class CylinderSpec(_Strict):
    center_m: Point2
    radius_m: Pos
    height_m: Pos
    segments: int = Field(20, ge=6, le=64)


class SphereSpec(_Strict):
    center_m: tuple[float, float, float]
    radius_m: Pos
    segments: int = Field(16, ge=6, le=48)


class BoardSpec(_Strict):
    """A display board: a thin poster panel on two legs, its face along its yaw direction's normal."""

    center_m: Point2
    width_m: Pos = 1.2
    height_m: Pos = 0.9
    bottom_m: float = Field(0.5, ge=0.0)  # [m] lower edge of the panel above the floor
    thickness_m: Pos = 0.04
    yaw_deg: float = 0.0  # 0: the panel spans y, its faces look along +-x


class SceneSpec(_Strict):
    name: str
    size_m: tuple[Pos, Pos]  # [m] (x extent, y extent) of the floor
    texture_seed: int = 0
    texture_px_per_m: Pos = 80.0  # [px/m] texture resolution of walls and objects
    floor_px_per_m: Pos = 40.0  # [px/m]
    tile_m: Pos = 2.0  # [m] large faces are split into tiles no larger than this
    wall_height_m: Pos = 2.5
    wall_thickness_m: Pos = 0.2
    outer_walls: bool = True
    ceiling: bool = False
    walls: list[WallSpec] = []
    boxes: list[BoxSpec] = []
    cylinders: list[CylinderSpec] = []
    spheres: list[SphereSpec] = []
    boards: list[BoardSpec] = []

    def all_walls(self) -> list[WallSpec]:
        """Interior walls plus, if asked, the four outer walls (their inner faces on the floor edge)."""
        walls = list(self.walls)
        if self.outer_walls:
            hx, hy = self.size_m[0] / 2.0, self.size_m[1] / 2.0
            t = self.wall_thickness_m / 2.0
            ex, ey = hx + t, hy + t  # centre lines just outside the floor
            corners = [(-ex, -ey), (ex, -ey), (ex, ey), (-ex, ey)]
            for i in range(4):
                a, b = corners[i], corners[(i + 1) % 4]
                # extend by a half thickness so the corners close
                walls.append(WallSpec(from_m=_extend(a, b, -t), to_m=_extend(b, a, -t)))
        return walls


def _extend(a: Point2, b: Point2, by: float) -> Point2:
    """Point a moved along the line a->b by `by` metres (negative: away from b)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    n = (dx * dx + dy * dy) ** 0.5
    return (a[0] + dx / n * by, a[1] + dy / n * by)


def resolve_scene_path(scene: str, base_dir: Path | None = None) -> Path:
    """A scene name (`basic`) -> `scenarios/worlds/basic.yaml`; a path is taken as is (relative to
    `base_dir` if given, e.g. the scenario file's folder)."""
    if scene.endswith((".yaml", ".yml")) or "/" in scene:
        return resolve_input_path(scene, base_dir)
    return WORLDS_DIR / f"{scene}.yaml"


def load_scene(scene: str | Path, base_dir: Path | None = None) -> SceneSpec:
    """Load and validate a scene YAML; errors name the file and the bad key."""
    path = scene if isinstance(scene, Path) else resolve_scene_path(scene, base_dir)
    if not path.exists():
        raise ConfigError(f"scene {scene!r}: cannot read {path}: no such file")
    data = read_yaml(path)  # bounded, UTF-8, finite numbers (simulator.input_files)
    return validated(SceneSpec, data, path)
