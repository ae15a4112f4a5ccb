# Paper Table 6: one edge memory budget, local single-device mode (backend, map and graph on the edge)
# vs cloud-edge (upload-ACK-release). Local M_edge grows by about 0.5 MB/s with the map and graph, so
# under 135 MB (M_0 = 120 MB) it runs out of memory about half-way; cloud-edge stays near M_0 + Q_t.
# The scenario's whole 150 s (a lap each, the frames the other sweeps render anyway): local M_edge grows
# with the map and graph (about 0.25 MB/s since the planar-scan maps), so under 135 MB (M_0 = 120 MB) it
# runs out of memory after about 60 s; cloud-edge stays near M_0 + Q_t. For the paper's long horizon
# (local crashed after 1,067 keyframes) set duration_s: 600 and budget_mb: 200 (renders new frames).
name: stress
experiment: stress
base: ../basic_2agents.yaml
set: {source: world, memory.budget_mb: 135, output.timeseries_interval_s: 5}
axes:
  mode: [local, cloud_edge]
