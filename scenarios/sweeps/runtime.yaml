# Paper Table 1: total runtime and per-frame tracking time, local (the edge runs the whole pipeline)
# vs cloud-edge (the edge only tracks), one agent on the real TUM RGB-D frames we have (the first 100
# frames of fr1_rpy, 9 of fr1_desk); the paper's six full TUM sequences are shown beside.
name: runtime
experiment: runtime
base: ../tum/fr1_rpy_cloud.yaml
axes:
  tum.sequences:
    name: sequence
    values: [[../shared/data/tum/fr1_rpy_100], [../shared/data/tum/fr1_desk_9]]
    labels: [fr1_rpy_100, fr1_desk_9]
  mode: [local, cloud_edge]
