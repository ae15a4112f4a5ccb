# Paper Fig. 12: fused maps with loop closure disabled and enabled, 2 agents, basic scene, the scenario's
# 150 s (agent 0 drives a full lap and comes back to where it started; agent 1 drives agent 0's corridors
# 15-60 s after it). The agents' odometry frames are tied by their known start poses (as Gazebo spawns
# them), so with loop closure off the cloud fuses what the odometry alone says, drift and all; with it on,
# the loops correct the drift before the maps are rebuilt. The drift knob: the edge makes map points only
# from depth up to 2.5 m (frontend.max_depth_m: edge APE RMSE 0.139 m over the 150 s, against 0.036 m
# with the frontend's default 8 m). Measured before the scans' median surfaces (issue 14, session 6):
# loop closure off, ghost share 0.33, occupied precision 0.50, collaborative APE 0.21 m; on, 0.002,
# 0.92 and 0.015 m.
name: loop_closure
experiment: loop_closure
base: ../basic_2agents.yaml
set: {source: world, backend.anchoring: known_initial_poses, frontend.max_depth_m: 2.5}
axes:
  backend.loop_closure: [false, true]
