# Paper Tables 1-3 (section 4.2): local single-device vs cloud-edge on every TUM-layout sequence we
# have (the first 100 frames of fr1_rpy, 9 of fr1_desk), on an embedded-class edge: one core at 0.5 x
# the calibration host, where tracking alone takes about the camera period (32 ms of 33 ms at 30 Hz).
# Table 1 reads the `block` points (every frame tracked: total runtime grows when the edge falls
# behind its camera, what the paper's Table 1 measures); Tables 2-3 the `realtime` points (a one-frame
# queue: a robot skips frames when it falls behind, and its tracking may fail). The keyframe codec is
# an axis: cloud-edge's edge encodes every keyframe (zlib, the paper's default, ~45 ms of host time
# for a 2.2 MB fr1 keyframe; lz4 ~4 ms), local mode encodes nothing but runs the whole backend.
# runtime_rendered.yaml adds the rendered agents' sequences.
name: runtime
experiment: runtime
base: ../tum/fr1_rpy_local.yaml
set: {edge.cores: 1, edge.speed: 0.5}
axes:
  tum.sequences:
    name: sequence
    values: [[../shared/data/tum/fr1_rpy_100], [../shared/data/tum/fr1_desk_9]]
    labels: [fr1_rpy_100, fr1_desk_9]
  frontend.codec:
    name: codec
    values: [zlib, lz4]
  mode: [local, cloud_edge]
  edge.frame_queue:
    name: frames
    values: [{size: 1, policy: block}, {size: 1, policy: drop_oldest}]
    labels: [block, realtime]
