# Paper Table 6: one edge memory budget, local single-device mode (backend, map and graph on the edge)
# vs cloud-edge (upload-ACK-release). Local M_edge grows by about 0.5 MB/s with the map and graph, so
# under 135 MB (M_0 = 120 MB) it runs out of memory about half-way; cloud-edge stays near M_0 + Q_t.
# Shortened to the shared 60 s recording to keep `make figures` under 45 minutes; for the paper's long
# horizon set duration_s: 600 and budget_mb: 200 (renders 2 x 6000 new frames).
name: stress
experiment: stress
base: ../basic_2agents.yaml
set: {source: world, duration_s: 60, memory.budget_mb: 135, output.timeseries_interval_s: 5}
axes:
  mode: [local, cloud_edge]
