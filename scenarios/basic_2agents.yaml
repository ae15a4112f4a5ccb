# Two agents in the basic 15 m x 15 m indoor scene (paper section 4.4, first experiment): what
# `make run` shows. Both drive the corridor ring counter-clockwise; agent 1 starts 5 m behind
# agent 0's start, so from about 20 s on it sees the places agent 0 saw ~18 s earlier (inter-agent
# loop closures tie its map into agent 0's frame, and the maps fuse). Unconstrained network:
# the paper's measured 0.25 ms uplink and 0.06 ms ACK delay through one 100 Mbit/s relay.
name: basic_2agents
seed: 1
source: world
duration_s: 60.0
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
      waypoints_m: [[-5.25, 0.0], [-5.25, -5.25], [5.25, -5.25], [5.25, 5.25], [-5.25, 5.25], [-5.25, 0.0]]
      speed_mps: 0.35
      turn_rate_dps: 30.0
link:
  uplink: {bandwidth_mbps: 100, delay_ms: 0.25}
  downlink: {delay_ms: 0.06}
  agents_per_cell: 2  # one relay to the cloud, shared by both agents (the paper's setup)
protocol: {ack_timeout_ms: 1000, window: 4, budget_mb: 256, policy: drop_oldest}
edge: {cores: 2, speed: 1.0}
cloud: {cores: 8, speed: 1.0}
memory: {base_mb: 120}
frontend: {kf_translation_m: 0.16}  # ~1.9 keyframes/s at 0.35 m/s, the paper's baseline rate
backend: {max_range_m: 7.0, z_min_m: 0.1}  # corridor walls are seen obliquely, up to ~7 m ahead
