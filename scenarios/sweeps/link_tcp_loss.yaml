# Paper Fig. 10 (random loss p) on real TCP, link-only: Bernoulli loss of packets (TCP segments and
# ACKs) on the uplink instead of whole keyframe messages; TCP recovers every loss, as delay.
# Beside link_loss (the paper's message-level drop node, where the application resends).
name: link_tcp_loss
experiment: tcp_loss
base: ../link/baseline_2agents.yaml
set: {duration_s: 60, link.transport: tcp, link.uplink.loss.model: bernoulli}
axes:
  link.uplink.loss.rate: {name: loss_pct, values: [0.0, 0.02, 0.05, 0.10, 0.20], labels: [0, 2, 5, 10, 20]}
