# Paper Fig. 10 (random loss p of keyframe messages on the uplink), 2 agents, basic scene, the
# scenario's 150 s.
name: loss
experiment: loss
base: ../basic_2agents.yaml
set: {source: world, link.uplink.loss.model: bernoulli}
axes:
  link.uplink.loss.rate: {name: loss_pct, values: [0.0, 0.02, 0.05, 0.10, 0.20], labels: [0, 2, 5, 10, 20]}
