# Calibration workload (`slamsim calibrate`): three robots for 180 s in the basic scene, each lap
# revisiting its own corridors and the others' (intra- and inter-agent loops, batch optimisations,
# map rebuilds), so every backend stage is timed on a map that grows to over 1,000 keyframes.
# Its own file (not basic_3agents.yaml), so changes to the paper's scenarios do not move the
# calibration workload.
name: calibration_basic_3agents_loops
seed: 1
source: world
duration_s: 180.0
world:
  scene: basic
  camera: {width: 640, height: 480, rate_hz: 10.0, mount: {height_m: 0.45, pitch_deg: 5.0}}
  depth_noise: {enabled: true, k_per_m: 0.0014}
  rgb_noise: {enabled: false}
  robots:
    - name: west
      waypoints_m: [[-5.25, -5.25], [0.0, -5.25], [0.0, 5.25], [-5.25, 5.25], [-5.25, -5.25]]
      speed_mps: 0.35
      turn_rate_dps: 30.0
    - name: east
      waypoints_m: [[5.25, 5.25], [5.25, -5.25], [0.0, -5.25], [0.0, 5.25], [5.25, 5.25]]
      speed_mps: 0.35
      turn_rate_dps: 30.0
    - name: ring
      waypoints_m: [[-5.25, 5.25], [-5.25, -5.25], [5.25, -5.25], [5.25, 5.25], [-5.25, 5.25]]
      speed_mps: 0.4
      turn_rate_dps: 30.0
frontend: {kf_translation_m: 0.16}
backend: {max_range_m: 7.0, z_min_m: 0.1}
