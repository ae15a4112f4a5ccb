# Paper Fig. 8, link-only: the two agents' synthetic keyframes (1.9 Hz x 0.50 MB each, offered load
# 2 x 7.6 = 15.2 Mbit/s) share one uplink cell, as both agents' uploads crossed the paper's one
# communication-simulation node. The cloud/input keyframe ratio is read 2 s after the replay ends
# (drain_s: 2): keyframes still queued then never reached the cloud "in time".
name: link_bandwidth
experiment: bandwidth
base: ../link/baseline_2agents.yaml
set: {duration_s: 60, drain_s: 2, link.agents_per_cell: 2}
axes:
  link.uplink.bandwidth_mbps: [100, 50, 30, 20, 15, 10, 5, 2, 1, 0.5, 0.25]
