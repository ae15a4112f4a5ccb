# Long horizon (paper Table 6 scale), link-only: 661 s of keyframes from two agents = 2,511 keyframes
# (the paper's cloud-edge count), under a 512 MB edge memory budget, with and without random outages
# (exponential on/off, mean 120 s on / 15 s off). Q_t and M_edge over time show the queue stays bounded.
name: link_stress
experiment: stress
base: ../link/baseline_2agents.yaml
set: {duration_s: 661, memory.budget_mb: 512, output.timeseries_interval_s: 5}
axes:
  link.uplink.outages.random:
    name: outages
    values: [null, {mean_on_s: 120, mean_off_s: 15}]
    labels: [none, random 120 s on / 15 s off]
