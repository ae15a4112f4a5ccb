# A stereo robot beside an RGB-D one in the basic scene (issue 19): both drive basic_2agents' lead route
# from the same start for its whole 150 s (one full lap of the corridor ring and back into the first
# corridor), agent 0 with the 640x480 RGB-D camera (the same frames as basic_2agents' agent 0), agent 1 with
# EuRoC's stereo camera (752x480 grey, 0.110 m baseline, preset euroc) at the same 10 Hz, rendered at one
# sample per pixel (2 x 2 costs 4x the rendering; the stereo pairs took 22 min on 2 cores at load 10-16).
# Unconstrained network as basic_2agents. benchmarks/bench_stereo.py runs both frontends alone over these
# frames.
name: basic_stereo
seed: 1
source: world
duration_s: 150.0
drain_s: 30.0
world:
  scene: basic
  camera: {width: 640, height: 480, rate_hz: 10.0, mount: {height_m: 0.45, pitch_deg: 5.0}}
  depth_noise: {enabled: true, k_per_m: 0.0014}
  rgb_noise: {enabled: false}
  robots:
    - name: lead
      waypoints_m: [[-5.25, -5.25], [5.25, -5.25], [5.25, 5.25], [-5.25, 5.25], [-5.25, -5.25]]
      speed_mps: 0.35
      turn_rate_dps: 30.0
    - name: stereo
      waypoints_m: [[-5.25, -5.25], [5.25, -5.25], [5.25, 5.25], [-5.25, 5.25], [-5.25, -5.25]]
      speed_mps: 0.35
      turn_rate_dps: 30.0
      camera: {preset: euroc, rate_hz: 10.0, supersampling: 1, mount: {height_m: 0.45, pitch_deg: 5.0}}
link:
  uplink: {bandwidth_mbps: 100, delay_ms: 0.25}
  downlink: {delay_ms: 0.06}
  agents_per_cell: 2
protocol: {ack_timeout_ms: 1000, window: 4, budget_mb: 256, policy: drop_oldest}
edge: {cores: 2, speed: 1.0}
cloud: {cores: 8, speed: 1.0}
memory: {base_mb: 120}
frontend: {kf_translation_m: 0.16}
backend: {max_range_m: 7.0, z_min_m: 0.1}
