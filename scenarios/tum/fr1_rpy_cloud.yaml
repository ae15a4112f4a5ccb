# One agent on the real TUM fr1_rpy frames (first 100), cloud-edge mode over an unconstrained link.
name: tum_fr1_rpy_cloud
seed: 1
source: tum
tum: {sequences: [../shared/data/tum/fr1_rpy_100]}
duration_s: 3.4
drain_s: 10
backend:
  vocabulary: {dbow2_path: ../shared/data/vocabulary/small_voc.yml.gz}
link:
  uplink: {bandwidth_mbps: 100, delay_ms: 0.25}
