"""Pure SLAM code (no SimPy): frontend, keyframe packets, loop closure, pose graph, occupancy maps."""
