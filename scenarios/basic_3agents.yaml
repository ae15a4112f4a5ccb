# Three agents in the basic 15 m x 15 m indoor scene: the two loops of basic_2agents plus an agent
# circling the whole corridor ring (it shares the west corridor heading south with agent 0).
name: basic_3agents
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
    - name: ring
      waypoints_m: [[-5.25, 5.25], [-5.25, -5.25], [5.25, -5.25], [5.25, 5.25], [-5.25, 5.25]]
      speed_mps: 0.4
      turn_rate_dps: 30.0
