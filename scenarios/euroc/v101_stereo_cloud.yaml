# One stereo agent on the real EuRoC V1_01 clip (95 rectified pairs, 20 Hz), cloud-edge mode over an
# unconstrained link: the stereo frontend on the edge, keyframes (left image + measured depth) to the cloud.
# The drone stands on the floor in this clip (its ground truth moves 2.4 mm): the motion thresholds never
# fire, and at the default tau_track (0.25) the frontend makes one keyframe; 0.6 makes 15, so the cloud
# has a trajectory to optimise and score.
name: euroc_v101_stereo_cloud
seed: 1
source: euroc
euroc: {sequences: [../shared/data/euroc/V1_01_micro]}
duration_s: 4.75
drain_s: 10
frontend: {tau_track: 0.6}
backend:
  vocabulary: {dbow2_path: ../shared/data/vocabulary/small_voc.yml.gz}
link:
  uplink: {bandwidth_mbps: 100, delay_ms: 0.25}
