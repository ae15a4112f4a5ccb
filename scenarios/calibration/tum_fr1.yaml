# Calibration workload (`slamsim calibrate`): the real TUM frames we have (fr1_rpy: fast rotation,
# 30 Hz; fr1_desk: a cluttered desk), for tracking on real images and real-sensor keyframes.
name: calibration_tum_fr1
seed: 1
source: tum
tum: {sequences: [../shared/data/tum/fr1_rpy_100, ../shared/data/tum/fr1_desk_9]}
duration_s: 3.4
backend:
  vocabulary: {dbow2_path: ../shared/data/vocabulary/small_voc.yml.gz}
