# Paper Fig. 9 (fixed delay d on the keyframe uplink), 2 agents, basic scene, 60 s.
name: delay
experiment: delay
base: ../basic_2agents.yaml
set: {source: world, duration_s: 60}
axes:
  link.uplink.delay_ms: [100, 300, 600, 1000]
