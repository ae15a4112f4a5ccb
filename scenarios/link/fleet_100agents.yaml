# Scale: a fleet of 100 agents (link-only synthetic keyframes, 1.9 Hz x 0.50 MB each) in cells of
# 10 agents sharing one 100 Mbit/s uplink (offered 76 Mbit/s per cell), 30 ms one-way delay.
name: link_fleet_100agents
seed: 1
duration_s: 60
agents: 100
source: synthetic
synthetic: {arrival: poisson, rate_hz: 1.9, mean_size_mb: 0.50}
link:
  uplink: {bandwidth_mbps: 100, delay_ms: 30}
  downlink: {delay_ms: 30}
  agents_per_cell: 10
protocol: {ack_timeout_ms: 1000, window: 4, budget_mb: 256, policy: drop_oldest}
output: {timeseries_interval_s: 5}
