# Calibration workload (`slamsim calibrate`): the real EuRoC V1_01 stereo clip (95 rectified 752x480
# pairs), so the stereo frontend's own work is priced: right-image ORB features, epipolar Hamming
# comparisons, SAD windows of the sub-pixel search and, at keyframes, the dense disparity cells.
# tau_track 0.6 as in scenarios/euroc/v101_stereo_cloud.yaml (the drone stands still; 15 keyframes).
name: calibration_euroc_v101_stereo
seed: 1
source: euroc
euroc: {sequences: [../shared/data/euroc/V1_01_micro]}
duration_s: 4.75
frontend: {tau_track: 0.6}
backend:
  vocabulary: {dbow2_path: ../shared/data/vocabulary/small_voc.yml.gz}
