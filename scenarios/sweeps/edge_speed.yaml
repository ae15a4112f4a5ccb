# Compute as a cause (issue 12): one agent on the real TUM fr1_rpy frames (30 Hz, fast rotation) with a
# real-time frame queue, local single-device vs cloud-edge, on edges from 0.1 to 1.0 x the calibration
# host (`edge.speed`) with 1 and 2 cores. Where tracking a frame (plus whatever shares the cores: the
# whole backend in local mode, encoding in cloud-edge mode) outlasts the camera period, frames are
# skipped and the frontend runs, as real code, on the frames it got: tracking gets harder and the
# trajectory worse, or fails. Points that skip frames run the frontend live once and are cached.
name: edge_speed
experiment: edge_speed
base: ../tum/fr1_rpy_local.yaml
axes:
  edge.speed: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]
  edge.cores: [1, 2]
  mode: [local, cloud_edge]
