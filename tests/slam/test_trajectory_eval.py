"""Collaborative APE: one alignment for all agents, so an error between the agents' frames counts."""

import numpy as np
import pytest

from simulator.slam.trajectory_eval import ape_rmse, collaborative_ape, trajectory


def loop(n: int, radius: float, centre: tuple[float, float]) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 0, 3] = centre[0] + radius * np.cos(a)
    poses[:, 1, 3] = centre[1] + radius * np.sin(a)
    return poses


def test_a_frame_offset_between_agents_shows_only_in_the_collaborative_ape():
    t = np.arange(200) * 0.5
    truth = [loop(200, 3.0, (0.0, 0.0)), loop(200, 2.0, (0.0, 0.0))]  # concentric: no rotation can help
    refs = [trajectory(t, p) for p in truth]
    estimate = [truth[0].copy(), truth[1].copy()]
    estimate[1][:, 0, 3] += 0.4  # agent 1's frame sits 0.4 m off along x in the global frame
    own = [ape_rmse(r, t, e) for r, e in zip(refs, estimate, strict=True)]
    assert own == pytest.approx([0.0, 0.0], abs=1e-9)  # each agent aligned on its own hides it
    overall, per_agent = collaborative_ape([(r, t, e) for r, e in zip(refs, estimate, strict=True)])
    # One alignment for both splits the offset: each agent is 0.2 m off.
    assert per_agent == pytest.approx([0.2, 0.2], abs=1e-6)
    assert overall == pytest.approx(0.2, abs=1e-6)


def test_collaborative_ape_of_a_consistent_global_frame_is_zero_and_skips_unmatched_agents():
    t = np.arange(50) * 0.5
    truth = [loop(50, 2.0, (0.0, 0.0)), loop(50, 2.0, (5.0, 1.0))]
    shift = np.eye(4)
    shift[:2, 3] = (3.0, -2.0)  # the whole global frame moved: an alignment removes it
    agents = [(trajectory(t, p), t, shift @ p) for p in truth]
    agents.append((trajectory(t, truth[0]), t + 1000.0, truth[0]))  # no timestamp matches
    overall, per_agent = collaborative_ape(agents)
    assert per_agent[:2] == pytest.approx([0.0, 0.0], abs=1e-9) and per_agent[2] is None
    assert overall == pytest.approx(0.0, abs=1e-9)
