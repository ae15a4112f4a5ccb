# A mixed fleet in the basic scene at low resolution: agent 0 carries an RGB-D camera, agent 1 a rectified
# stereo pair (grey, 0.12 m baseline; one sample per pixel, for speed) on the same route, 2 m behind;
# both through the same system.
name: tiny_stereo_world
seed: 3
source: world
duration_s: 6.0
drain_s: 10.0
world:
  scene: basic
  camera: {width: 320, height: 240, rate_hz: 10.0, mount: {height_m: 0.45, pitch_deg: 5.0}}
  robots:
    - waypoints_m: [[-5.25, -5.25], [5.25, -5.25], [5.25, 5.25], [-5.25, 5.25]]
      speed_mps: 0.35
    - waypoints_m: [[-5.25, -3.25], [-5.25, -5.25], [5.25, -5.25], [5.25, 5.25], [-5.25, 5.25]]
      speed_mps: 0.35
      camera: {type: stereo, baseline_m: 0.12, grey: true, supersampling: 1, width: 320, height: 240,
               rate_hz: 10.0, mount: {height_m: 0.45, pitch_deg: 5.0}}
link:
  uplink: {bandwidth_mbps: 20, delay_ms: 50, jitter_ms: 20, loss: {model: bernoulli, rate: 0.1}}
  agents_per_cell: 2
frontend: {kf_translation_m: 0.16}
backend: {max_range_m: 7.0, z_min_m: 0.1}
