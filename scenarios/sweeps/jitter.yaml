# Paper Fig. 9 (jitter 300 ms +/- J, uniform), 2 agents, basic scene, the scenario's 150 s.
name: jitter
experiment: jitter
base: ../basic_2agents.yaml
set: {source: world, link.uplink.delay_ms: 300}
axes:
  link.uplink.jitter_ms: [100, 200, 400, 600]
