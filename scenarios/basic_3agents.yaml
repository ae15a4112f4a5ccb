# Three agents in the basic 15 m x 15 m indoor scene: basic_2agents' two robots (same paths, same
# frames) plus agent 2, which starts in the south corridor 5.25 m ahead of agent 0, loops the east
# half of the ring counter-clockwise (agent 0 follows it up the east corridor: inter-agent loops
# from about 15 s) and crosses the central room southwards, the side agent 1 never sees it from
# (its loop takes 105 s).
name: basic_3agents
duration_s: 150.0
seed: 1
source: world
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
    - name: follower
      waypoints_m: [[-5.25, 0.0], [-5.25, -5.25], [0.0, -5.25], [0.0, 5.25], [-5.25, 5.25], [-5.25, 0.0]]
      speed_mps: 0.35
      turn_rate_dps: 30.0
    - name: east
      waypoints_m: [[0.0, -5.25], [5.25, -5.25], [5.25, 5.25], [0.0, 5.25], [0.0, -5.25]]
      speed_mps: 0.35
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
