# Paper Fig. 12: fused maps with loop closure disabled and enabled, 2 agents, basic scene, the same
# 60 s of frames as the communication sweeps (both agents cross the central room: inter-agent loops).
name: loop_closure
experiment: loop_closure
base: ../basic_2agents.yaml
set: {source: world, duration_s: 60}
axes:
  backend.loop_closure: [false, true]
