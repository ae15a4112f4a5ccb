# One stereo agent on the real EuRoC V1_01 clip (95 rectified pairs, 20 Hz), cloud-edge mode over an
# unconstrained link: the stereo frontend on the edge, keyframes (left image + measured depth) to the cloud.
name: euroc_v101_stereo_cloud
seed: 1
source: euroc
euroc: {sequences: [../shared/data/euroc/V1_01_micro]}
duration_s: 4.75
drain_s: 10
backend:
  vocabulary: {dbow2_path: ../shared/data/vocabulary/small_voc.yml.gz}
link:
  uplink: {bandwidth_mbps: 100, delay_ms: 0.25}
