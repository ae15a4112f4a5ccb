"""Per-agent SLAM metrics computed from what the run left."""

import numpy as np

from simulator.system.slam_outputs import edge_frame_counts


def test_frames_tracked_by_edge_leaves_out_lost_frames():
    tracked = np.array([True, True, False, True, False, True, True])
    assert edge_frame_counts(tracked, 5) == {"frames_processed": 5, "frames_tracked_by_edge": 3, "frames_lost": 2}
    assert edge_frame_counts(tracked, 0) == {"frames_processed": 0, "frames_tracked_by_edge": 0, "frames_lost": 0}
