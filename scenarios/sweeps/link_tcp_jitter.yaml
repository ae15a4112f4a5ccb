# Paper Fig. 9 (jitter 300 ms +/- J) on real TCP, link-only: netem's uniform jitter per packet
# (the rate limit keeps order), beside link_jitter (the paper's message-level drop node).
name: link_tcp_jitter
experiment: tcp_jitter
base: ../link/baseline_2agents.yaml
set: {duration_s: 60, link.transport: tcp, link.uplink.delay_ms: 300}
axes:
  link.uplink.jitter_ms: [100, 200, 400, 600]
