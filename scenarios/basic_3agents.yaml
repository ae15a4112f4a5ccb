# Three agents in the basic 15 m x 15 m indoor scene: the two loops of basic_2agents plus an agent
# circling the whole corridor ring (it shares the west corridor heading south with agent 0).
name: basic_3agents
duration_s: 120.0
seed: 1
source: world
drain_s: 30.0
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
link:
  uplink: {bandwidth_mbps: 100, delay_ms: 0.25}
  downlink: {delay_ms: 0.06}
  agents_per_cell: 3  # one relay to the cloud, shared by all agents (the paper's setup)
protocol: {ack_timeout_ms: 1000, window: 4, budget_mb: 256, policy: drop_oldest}
edge: {cores: 2, speed: 1.0}
cloud: {cores: 8, speed: 1.0}
memory: {base_mb: 120}
frontend: {kf_translation_m: 0.16}  # ~1.9 keyframes/s at 0.35 m/s, the paper's baseline rate
backend: {max_range_m: 7.0, z_min_m: 0.1}  # corridor walls are seen obliquely, up to ~7 m ahead
