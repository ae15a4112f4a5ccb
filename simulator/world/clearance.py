"""How close a robot's waypoint path comes to the scene's walls and obstacles (2D footprints).

Used to check hand-written paths: a path that crosses a box would render the camera inside it.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from simulator.world.scene_spec import SceneSpec

ROBOT_RADIUS_M = 0.18  # TurtleBot 3 Waffle: 0.28 m x 0.31 m footprint


def _rect_distance(
    points: np.ndarray, centre: tuple[float, float], half: tuple[float, float], yaw: float
) -> np.ndarray:
    """Distance from points (N, 2) to a yawed rectangle (0 inside)."""
    c, s = math.cos(yaw), math.sin(yaw)
    d = points - np.asarray(centre)
    local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)
    q = np.abs(local) - np.asarray(half)
    return np.linalg.norm(np.maximum(q, 0.0), axis=1)


def footprint_distance(spec: SceneSpec, points: np.ndarray) -> np.ndarray:
    """Distance (N,) from each floor point to the nearest wall or obstacle footprint."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    best = np.full(len(pts), np.inf)
    for w in spec.all_walls():
        (ax, ay), (bx, by) = w.from_m, w.to_m
        length = math.dist(w.from_m, w.to_m)
        thick = (w.thickness_m or spec.wall_thickness_m) / 2.0
        yaw = math.atan2(by - ay, bx - ax)
        best = np.minimum(best, _rect_distance(pts, ((ax + bx) / 2, (ay + by) / 2), (length / 2, thick), yaw))
    for b in spec.boxes:
        half = (b.size_m[0] / 2, b.size_m[1] / 2)
        best = np.minimum(best, _rect_distance(pts, b.center_m, half, math.radians(b.yaw_deg)))
    for board in spec.boards:
        half = (board.thickness_m / 2, board.width_m / 2)
        best = np.minimum(best, _rect_distance(pts, board.center_m, half, math.radians(board.yaw_deg)))
    for cyl in spec.cylinders:
        best = np.minimum(best, np.maximum(np.linalg.norm(pts - cyl.center_m, axis=1) - cyl.radius_m, 0.0))
    for sph in spec.spheres:
        best = np.minimum(best, np.maximum(np.linalg.norm(pts - sph.center_m[:2], axis=1) - sph.radius_m, 0.0))
    return best


def path_clearance_m(spec: SceneSpec, waypoints: list[tuple[float, float]], loop: bool, step_m: float = 0.05) -> float:
    """Smallest distance between the straight legs of a path and any footprint."""
    wps = list(waypoints) + ([waypoints[0]] if loop else [])
    samples = []
    for a, b in itertools.pairwise(wps):
        n = max(2, int(math.dist(a, b) / step_m) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        samples.append(np.asarray(a) * (1 - t) + np.asarray(b) * t)
    return float(footprint_distance(spec, np.concatenate(samples)).min())
