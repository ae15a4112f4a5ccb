# Paper Fig. 12: fused maps with loop closure disabled and enabled, 2 agents, basic scene (full run).
name: loop_closure
experiment: loop_closure
base: ../basic_2agents.yaml
axes:
  backend.loop_closure: [false, true]
