# The same agent as fr1_rpy_cloud.yaml on a single device (the paper's local mode, Tables 1-3): the
# whole backend (insert, loop detection and verification, pose graph and batch optimisations, grid
# updates and rebuilds) runs on the edge's own cores beside tracking, and keyframes never leave it.
# The camera delivers frames at 30 Hz into a one-frame queue (a robot in real time: a frame that
# waits while a newer one arrives is skipped).
name: tum_fr1_rpy_local
seed: 1
source: tum
mode: local
tum: {sequences: [../shared/data/tum/fr1_rpy_100]}
duration_s: 3.4
drain_s: 10
edge: {cores: 2, speed: 1.0, frame_queue: {size: 1, policy: drop_oldest}}
backend:
  vocabulary: {dbow2_path: ../shared/data/vocabulary/small_voc.yml.gz}
