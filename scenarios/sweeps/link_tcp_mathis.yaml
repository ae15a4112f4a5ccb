# TCP's loss-limited goodput (Mathis et al. 1997: MSS / (RTT sqrt(p)) x sqrt(3/2)) across delay and
# loss, link-only: one agent offering 80 Mbit/s (0.1 MB at 100 Hz) on a 100 Mbit/s uplink with random
# packet loss, the application never resending (TCP alone recovers), 60 s.
name: link_tcp_mathis
experiment: tcp_mathis
base: ../link/baseline_2agents.yaml
set:
  agents: 1
  duration_s: 60
  drain_s: 0
  synthetic: {arrival: periodic, rate_hz: 100.0, mean_size_mb: 0.1}
  link.transport: tcp
  link.uplink.loss.model: bernoulli
  protocol: {window: 10000, ack_timeout_ms: 10000000, max_timeout_ms: 10000000, budget_mb: 100000}
axes:
  link.uplink.delay_ms: [25, 50, 100, 200]
  link.uplink.loss.rate: {name: loss_pct, values: [0.005, 0.01, 0.02, 0.05], labels: [0.5, 1, 2, 5]}
