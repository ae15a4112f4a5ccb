# Calibration workload (`slamsim calibrate`): the TUM frames of tum_fr1.yaml with the frontend's local
# bundle adjustment at keyframes (`local_ba`, off by default), so its work (observations, points and
# Levenberg-Marquardt iterations of the window) is priced.
name: calibration_tum_fr1_local_ba
seed: 1
source: tum
tum: {sequences: [../shared/data/tum/fr1_rpy_100, ../shared/data/tum/fr1_desk_9]}
duration_s: 3.4
frontend: {local_ba: true}
backend:
  vocabulary: {dbow2_path: ../shared/data/vocabulary/small_voc.yml.gz}
