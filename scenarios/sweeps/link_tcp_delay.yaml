# Paper Fig. 9 (fixed delay) on real TCP, link-only: the same keyframes and the paper's protocol
# (window 4, T_ack 1 s) over one TCP connection per agent up and one down (link.transport: tcp,
# CUBIC, Linux defaults). Beside link_delay (the paper's message-level drop node).
name: link_tcp_delay
experiment: tcp_delay
base: ../link/baseline_2agents.yaml
set: {duration_s: 60, link.transport: tcp}
axes:
  link.uplink.delay_ms: [100, 300, 600, 1000]
