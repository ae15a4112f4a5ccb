"""Algorithm 1: equal weights over the agents with a valid observation, unknown where none."""

import numpy as np
import pytest

from simulator.slam.fusion import fuse_grids, merge_probability_grids, transform_grid_2d
from simulator.slam.occupancy import InverseSensorModel, OccupancyGrid, probability

U = -1.0


def test_two_grids_with_known_overlap():
    a = np.array([[0.2, 0.9, U], [U, 0.1, U]])
    b = np.array([[0.6, U, U], [0.7, 0.3, U]])
    fused = merge_probability_grids([a, b], p_unknown=U)
    expected = np.array([[(0.2 + 0.6) / 2, 0.9, U], [0.7, (0.1 + 0.3) / 2, U]])
    np.testing.assert_array_equal(fused, expected)


def test_three_grids_weights_are_one_over_valid_count():
    a = np.array([[0.3, 0.3, U]])
    b = np.array([[0.6, U, U]])
    c = np.array([[0.9, 0.9, 0.9]])
    fused = merge_probability_grids([a, b, c], p_unknown=U)
    np.testing.assert_array_equal(fused, [[(0.3 + 0.6 + 0.9) / 3, (0.3 + 0.9) / 2, 0.9]])


def test_shape_mismatch_is_rejected():
    with pytest.raises(ValueError, match="shape"):
        merge_probability_grids([np.zeros((2, 2)), np.zeros((2, 3))])
    with pytest.raises(ValueError, match="at least one"):
        merge_probability_grids([])


def test_fuse_log_odds_grids_on_shared_lattice():
    model = InverseSensorModel(delta_m=0.06)
    g1 = OccupancyGrid(0.1, model)
    g2 = OccupancyGrid(0.1, model)
    g1.integrate_rays(np.array([0.05, 0.05]), np.array([[0.55, 0.05]]))  # cells x 0..5 on row y = 0
    g2.integrate_rays(np.array([0.35, 0.05]), np.array([[0.85, 0.05]]))  # cells x 3..8
    fused, box = fuse_grids([g1, g2], p_unknown=U)
    assert box == (0, 0, 9, 1)
    pf, po = probability(model.l_free), probability(model.l_occ)
    expected = [pf, pf, pf, pf, pf, (po + pf) / 2, pf, pf, po]
    np.testing.assert_allclose(fused[0], expected, rtol=1e-6)


def test_eq8_rotation_and_translation():
    prob = np.array([[0.1, 0.9]])  # two cells along +x from the origin, resolution 1
    out, origin = transform_grid_2d(prob, 1.0, (0.0, 0.0), np.pi / 2, (5.0, 0.0), p_unknown=U)
    # Rotated by 90 degrees the row becomes a column along +y, shifted to x in [4, 5].
    assert origin == pytest.approx((4.0, 0.0))
    np.testing.assert_array_equal(out[:, 0], [0.1, 0.9])


def test_a_cell_one_agent_saw_once_stays_free_beside_another_agents_well_observed_one():
    # Agent B's cell at the clamp (p = 0.12), agent A's seen once (p_miss = 0.35): the equal-weight mean
    # 0.235 is free on the saved map (< 0.25), so the edges of one agent's view leave no unknown streaks.
    model = InverseSensorModel()
    once, many = probability(model.l_free), probability(model.l_min)
    fused = merge_probability_grids([np.array([[once]]), np.array([[many]])], p_unknown=U)
    from simulator.slam.map_io import map_from_probability

    assert map_from_probability(fused, 0.05, (0.0, 0.0)).data[0, 0] == 0
    assert map_from_probability(np.array([[once]]), 0.05, (0.0, 0.0)).data[0, 0] == -1  # alone: not yet
    twice = probability(2 * model.l_free)
    assert map_from_probability(np.array([[twice]]), 0.05, (0.0, 0.0)).data[0, 0] == 0
