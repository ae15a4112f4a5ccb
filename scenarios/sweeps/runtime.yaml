# Paper Table 1: total runtime and per-frame tracking time, local (edge does everything) vs cloud-edge
# (edge tracks only), on the basic 2-agent scene for 60 s (the paper used TUM sequences; ours are the
# rendered scene, the paper's TUM numbers are shown beside).
name: runtime
experiment: runtime
base: ../basic_2agents.yaml
set: {duration_s: 60}
axes:
  mode: [local, cloud_edge]
