# Paper Tables 1-3 on the rendered agents' sequences (the two robots of basic_2agents.yaml, 60 s at
# 10 Hz), local single-device (each robot runs the whole backend on its own edge) vs cloud-edge, on
# the same embedded-class edge as runtime.yaml; block and real-time frame queues as there.
name: runtime_rendered
experiment: runtime
base: ../basic_2agents.yaml
set: {source: world, duration_s: 60, drain_s: 30, edge.cores: 1, edge.speed: 0.5}
axes:
  mode: [local, cloud_edge]
  edge.frame_queue:
    name: frames
    values: [{size: 1, policy: block}, {size: 1, policy: drop_oldest}]
    labels: [block, realtime]
