# Two agents in the basic 15 m x 15 m indoor scene (paper section 4.4, first experiment).
# Both loop through the central room northwards (shared views for inter-agent loop closure and map
# fusion); agent 0 loops in the west half, agent 1 in the east half, each revisiting its start.
name: basic_2agents
duration_s: 120.0
seed: 1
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
