# Paper Fig. 9 (fixed delay d on the keyframe uplink), 2 agents, basic scene, the scenario's 150 s.
name: delay
experiment: delay
base: ../basic_2agents.yaml
set: {source: world}
axes:
  link.uplink.delay_ms: [100, 300, 600, 1000]
