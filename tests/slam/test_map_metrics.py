"""The ground-truth raster of a scene spec, what a perfect sensor observes in it, and map scores."""

import math

import numpy as np
import pytest

from simulator.slam.map_metrics import Raster, crop, observable, score_map
from simulator.world.map_truth import truth_raster
from simulator.world.scene_spec import SceneSpec

RES = 0.05


def room() -> SceneSpec:
    """A 4 m x 4 m room (outer walls), one inner wall, a low box, a hanging box, a sphere, a board."""
    return SceneSpec.model_validate(
        {
            "name": "room",
            "size_m": [4.0, 4.0],
            "walls": [{"from_m": [0.0, 0.0], "to_m": [1.0, 0.0]}],
            "boxes": [
                {"center_m": [-1.0, 1.0], "size_m": [0.4, 0.4, 0.05]},  # below the band
                {"center_m": [1.0, 1.0], "size_m": [0.4, 0.4, 0.3], "elevation_m": 1.6},  # above it
                {"center_m": [-1.0, -1.0], "size_m": [0.5, 0.3, 0.5], "yaw_deg": 90},
            ],
            "spheres": [{"center_m": [1.0, -1.0, 1.7], "radius_m": 0.5}],
            "boards": [{"center_m": [0.0, 1.5], "width_m": 1.0, "bottom_m": 0.5}],
        }
    )


def cells_of(truth, x: float, y: float) -> bool:
    ix, iy = math.floor(x / RES) - truth.origin_cell[0], math.floor(y / RES) - truth.origin_cell[1]
    return bool(truth.occupied[iy, ix])


def test_truth_raster_follows_the_spec_in_the_height_band():
    truth = truth_raster(room(), RES, 0.1, 1.5)
    # the inner wall: x in [0, 1], y in [-0.1, 0.1] -> cells ix 0..19, iy -2..1, nothing beyond
    assert all(cells_of(truth, 0.025 + 0.05 * i, y) for i in range(20) for y in (-0.075, -0.025, 0.025, 0.075))
    assert not cells_of(truth, 1.025, 0.0) and not cells_of(truth, 0.5, 0.125) and not cells_of(truth, 0.5, -0.125)
    # outer walls just outside the floor; the floor itself is free
    assert cells_of(truth, 2.05, 0.5) and cells_of(truth, -2.05, 0.5) and cells_of(truth, 0.5, 2.05)
    assert not cells_of(truth, 1.9, 0.5)
    # boxes: below / above the band are not obstacles; the yawed one spans 0.3 in x, 0.5 in y
    assert not cells_of(truth, -1.0, 1.0) and not cells_of(truth, 1.0, 1.0)
    assert cells_of(truth, -1.0 + 0.125, -1.0 + 0.225) and not cells_of(truth, -1.0 + 0.175, -1.0)
    # the sphere (centre 1.7 m, radius 0.5) reaches 0.2 m into the band: a disc of radius sqrt(0.25 - 0.04)
    r = math.sqrt(0.5**2 - 0.2**2)
    assert cells_of(truth, 1.0 + r - 0.03, -1.0) and not cells_of(truth, 1.0 + r + 0.06, -1.0)
    # the board: panel (4 cm thick along x, 1 m wide in y... yaw 0 spans y) and its legs
    assert cells_of(truth, 0.0, 1.5) and cells_of(truth, 0.0, 1.95)
    high = truth_raster(room(), RES, 0.1, 0.4)  # below the panel: only the legs are left
    assert not cells_of(high, 0.0, 1.5) and cells_of(high, 0.0, 1.5 + 0.46) and cells_of(high, 0.0, 1.5 - 0.46)


def test_observable_stops_at_walls_and_keeps_to_the_field_of_view():
    truth = truth_raster(room(), RES, 0.1, 1.5)
    raster = Raster(truth.occupied, truth.origin_cell)
    # at (-0.5, 0.5) looking +x: the inner wall is below the view, the outer wall 2.5 m ahead
    free, surface = observable(raster, RES, np.array([[-0.5, 0.5]]), np.array([0.0]), math.radians(30), 5.0)
    assert not np.any(free & truth.occupied)
    ox, oy = truth.origin_cell
    iy, ix = np.nonzero(free)
    x, y = (ix + ox + 0.5) * RES, (iy + oy + 0.5) * RES
    assert x.max() < 2.0 and x.min() >= -0.55
    assert np.all(np.abs(np.arctan2(y - 0.5, x + 0.5)) <= math.radians(30) + RES / np.maximum(np.hypot(x + 0.5, y - 0.5), RES))
    sy, sx = np.nonzero(surface)
    assert np.all(truth.occupied[sy, sx])
    assert ((sx + ox + 0.5) * RES > 2.0).sum() > 20  # the outer wall ahead is seen
    # range limit: 1 m
    near, _ = observable(raster, RES, np.array([[-0.5, 0.5]]), np.array([0.0]), math.radians(30), 1.0)
    iy, ix = np.nonzero(near)
    assert np.hypot((ix + ox + 0.5) * RES + 0.5, (iy + oy + 0.5) * RES - 0.5).max() <= 1.0 + RES


def _as_map(occupied: np.ndarray, known: np.ndarray) -> np.ndarray:
    return np.where(known, np.where(occupied, 0.97, 0.12), -1.0)


@pytest.fixture(scope="module")
def setting():
    truth = truth_raster(room(), RES, 0.1, 1.5)
    raster = Raster(truth.occupied, truth.origin_cell)
    poses = np.array([[-1.5, 1.5], [1.5, -1.5], [-1.5, -1.5]])
    heading = np.array([-0.7, 2.4, 0.8])
    free, surface = observable(raster, RES, poses, heading, math.radians(31), 5.0)
    return truth, raster, free, surface


def score(prob: Raster, setting) -> dict:
    truth, raster, free, surface = setting
    return score_map(prob, raster, free, surface, RES, 0.65, 0.25, -1.0).as_dict()


def test_the_truth_itself_scores_perfectly(setting):
    truth, raster, free, surface = setting
    s = score(Raster(_as_map(truth.occupied, free | surface), truth.origin_cell), setting)
    assert s["coverage"] == 1.0 and s["occupied_precision"] == 1.0 and s["occupied_recall"] == 1.0
    assert s["ghost_share"] == 0.0 and s["free_precision"] == 1.0


def test_a_shifted_copy_shows_as_ghosts_and_an_empty_map_covers_nothing(setting):
    truth, raster, free, surface = setting
    good = _as_map(truth.occupied, free | surface)
    doubled = good.copy()
    ox, oy = truth.origin_cell
    rows = slice(-2 - oy + 10, 2 - oy + 10)  # the inner wall (y in [-0.1, 0.1]) again 0.5 m further north
    doubled[rows, -ox : 20 - ox] = 0.97
    s = score(Raster(doubled, truth.origin_cell), setting)
    n_good = int((good > 0.65).sum())
    assert s["ghost_share"] == pytest.approx(80 / (n_good + 80))
    assert s["occupied_precision"] == pytest.approx(n_good / (n_good + 80)) and s["occupied_recall"] == 1.0
    # a map that knows nothing, and one that strays outside the truth's box
    empty = score(Raster(np.full((3, 3), -1.0), (0, 0)), setting)
    assert empty["coverage"] == 0.0 and empty["occupied_precision"] is None
    far = score(Raster(np.full((2, 2), 0.97), (200, 200)), setting)
    assert far["ghost_share"] == 1.0


def test_crop_fills_outside():
    r = Raster(np.arange(6.0).reshape(2, 3), (1, 1))
    np.testing.assert_array_equal(crop(r, (0, 0, 3, 2), -1.0), [[-1, -1, -1], [-1, 0, 1]])
