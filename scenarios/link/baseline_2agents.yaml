# Link-only baseline: two agents' synthetic keyframes (1.9 Hz, 0.50 MB zlib-compressed, as in the
# paper's section 4.1) over a 100 Mbit/s uplink with the paper's measured delays.
name: link_baseline_2agents
seed: 1
duration_s: 60
agents: 2
source: synthetic
synthetic: {arrival: periodic, rate_hz: 1.9, mean_size_mb: 0.50}
link:
  uplink: {bandwidth_mbps: 100, delay_ms: 0.25}
  downlink: {delay_ms: 0.06}
protocol: {ack_timeout_ms: 1000, window: 4, budget_mb: 256, policy: drop_oldest}
