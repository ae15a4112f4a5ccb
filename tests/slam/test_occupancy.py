"""Eq. 5-7 on a hand-made ray whose answer is worked out by hand."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from simulator.slam.occupancy import (
    InverseSensorModel,
    OccupancyGrid,
    log_odds,
    probability,
    traversed_cells,
)

SENSOR = np.array([0.025, 0.025])
MODEL = InverseSensorModel(l_occ=0.85, l_free=-0.4, l_prior=0.0, l_min=-2.0, l_max=3.5, delta_m=0.04)


def _observe(grid: OccupancyGrid) -> int:
    # One ray along +x from the sensor to an obstacle 0.2 m ahead.
    return grid.integrate_rays(SENSOR, np.array([[0.225, 0.025]]))


def test_log_odds_is_eq5_and_inverts():
    p = np.array([0.1, 0.5, 0.9])
    np.testing.assert_allclose(log_odds(p), np.log(p / (1 - p)))
    np.testing.assert_allclose(probability(log_odds(p)), p)


def test_single_ray_follows_eq7():
    grid = OccupancyGrid(0.05, MODEL)
    # r = 0.2; cell ix has centre distance d = 0.05 * ix. Free: d < r - delta = 0.16 -> ix 0..3.
    # Occupied: |r - d| < 0.04 -> ix 4 (also the endpoint cell, x = 0.225). ix 5 (d = 0.25) is crossed
    # (the segment runs to r + delta = 0.24 past the sensor) but is "otherwise": no update.
    assert _observe(grid) == 5
    prob = grid.probability_grid(p_unknown=-1.0, bounds=(0, 0, 7, 1))
    expected_l = np.array([-0.4, -0.4, -0.4, -0.4, 0.85])
    np.testing.assert_allclose(prob[0, :5], probability(expected_l))
    np.testing.assert_array_equal(prob[0, 5:], [-1.0, -1.0])
    # Nothing else observed.
    assert grid.observed.sum() == 5


def test_recursive_update_and_clamping():
    grid = OccupancyGrid(0.05, MODEL)
    for _ in range(2):
        _observe(grid)
    prob = grid.probability_grid(bounds=(0, 0, 5, 1))
    np.testing.assert_allclose(prob[0], probability(np.array([-0.8, -0.8, -0.8, -0.8, 1.7])), rtol=1e-6)
    for _ in range(20):
        _observe(grid)
    lo = grid.probability_grid(bounds=(0, 0, 5, 1))
    np.testing.assert_allclose(lo[0], probability(np.array([-2.0, -2.0, -2.0, -2.0, 3.5])), rtol=1e-6)


def test_prior_is_subtracted_as_in_eq6():
    model = InverseSensorModel(l_occ=1.0, l_free=-0.5, l_prior=0.25, l_min=-5, l_max=5, delta_m=0.04)
    grid = OccupancyGrid(0.05, model)
    _observe(grid)
    # L = L_0 + L_inv - L_0 = L_inv after one observation.
    prob = grid.probability_grid(bounds=(0, 0, 5, 1))
    np.testing.assert_allclose(prob[0], probability(np.array([-0.5] * 4 + [1.0])), rtol=1e-6)


def test_occupied_wins_within_one_observation_and_grid_grows():
    grid = OccupancyGrid(0.1, MODEL)
    # Two rays from the origin along +x: one ends at 0.55 (cell 5), the other passes it and ends at 1.05.
    n = grid.integrate_rays(np.array([0.05, 0.05]), np.array([[0.55, 0.05], [1.05, 0.05]]))
    prob = grid.probability_grid(bounds=(0, 0, 11, 1))
    assert prob[0, 5] == pytest.approx(probability(0.85))
    assert prob[0, 10] == pytest.approx(probability(0.85))
    assert prob[0, 6] == pytest.approx(probability(-0.4))
    assert n == 11
    grid.integrate_rays(np.array([0.05, 0.05]), np.array([[-20.0, -30.0]]))
    assert grid.bounds_cells()[0] <= -200 and grid.bounds_cells()[1] <= -300
    assert grid.probability_grid(bounds=(0, 0, 11, 1))[0, 5] == pytest.approx(probability(0.85))


def _segment_meets_cell(s: np.ndarray, d: np.ndarray, length: float, cell: tuple[int, int], res: float) -> bool:
    """Liang-Barsky: does s + t d, t in [0, length], touch the closed cell box (1e-9 m slack)?"""
    lo_t, hi_t = 0.0, length
    for ax in (0, 1):
        lo, hi = cell[ax] * res - 1e-9, (cell[ax] + 1) * res + 1e-9
        if d[ax] == 0.0:
            if not lo <= s[ax] <= hi:
                return False
            continue
        with np.errstate(over="ignore"):  # a direction within 1e-300 of an axis: +-inf, the right limits
            t0, t1 = sorted(((lo - s[ax]) / d[ax], (hi - s[ax]) / d[ax]))
        lo_t, hi_t = max(lo_t, t0), min(hi_t, t1)
    return lo_t <= hi_t


@settings(max_examples=60, deadline=None)
@example(sx=0.0, sy=0.85, angle=2.225073858507e-311, length=1.0)  # subnormal direction: t overflowed
@given(
    sx=st.floats(-3, 3),
    sy=st.floats(-3, 3),
    angle=st.floats(0, 2 * np.pi),
    length=st.floats(0.01, 4.0),
)
def test_traversed_cells_are_exactly_the_cells_on_the_segment(sx, sy, angle, length):
    res = 0.05
    s = np.array([sx, sy])
    d = np.array([np.cos(angle), np.sin(angle)])
    cells, ray = traversed_cells(s, d[None, :], np.array([length]), res)
    got = set(map(tuple, cells.tolist()))
    t = np.linspace(0.0, length, 20000)
    points = (s + t[:, None] * d) / res
    # a point within 1e-9 m of a grid line is on both sides of it, as far as rounding can tell
    clear = np.all(np.abs(points - np.round(points)) * res > 1e-9, axis=1)
    sampled = set(map(tuple, np.floor(points[clear]).astype(int).tolist()))
    assert sampled <= got  # nothing the segment passes through is missed
    assert all(_segment_meets_cell(s, d, length, c, res) for c in got)  # and nothing it misses is added
    assert np.all(ray == 0)
