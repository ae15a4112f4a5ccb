# Paper Table 6: long horizon under one edge memory budget, local single-device mode (backend, map and
# graph on the edge) vs cloud-edge (upload-ACK-release). The `mode` key comes with the system layer;
# the budget is chosen so that local mode runs out of memory part-way while cloud-edge completes.
name: stress
experiment: stress
base: ../basic_2agents.yaml
set: {duration_s: 300, memory.budget_mb: 400, output.timeseries_interval_s: 5}
axes:
  mode: [local, cloud_edge]
