# Paper Fig. 9 (fixed delay), link-only: one-way uplink delay d; T_ack stays 1 s, so d = 1000 ms
# makes every first attempt time out (retransmitted, re-acknowledged, inserted once).
name: link_delay
experiment: delay
base: ../link/baseline_2agents.yaml
set: {duration_s: 60}
axes:
  link.uplink.delay_ms: [100, 300, 600, 1000]
