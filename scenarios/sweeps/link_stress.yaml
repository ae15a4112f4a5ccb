# Long horizon (paper Table 6 scale), link-only: 661 s of keyframes from two agents = 2,511 keyframes
# (the paper's cloud-edge count) with and without random outages (exponential on/off, mean 120 s on /
# 15 s off). Q_t holds at most 40 MB of keyframes (protocol.budget_mb, drop-oldest beyond), so M_edge
# = 120 MB base + window + Q_t stays under the 170 MB edge budget whatever the outages do.
name: link_stress
experiment: stress
base: ../link/baseline_2agents.yaml
set: {duration_s: 661, protocol.budget_mb: 40, memory.budget_mb: 170, output.timeseries_interval_s: 5}
axes:
  link.uplink.outages.random:
    name: outages
    values: [null, {mean_on_s: 120, mean_off_s: 15}]
    labels: [none, random 120 s on / 15 s off]
