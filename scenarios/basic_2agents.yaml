# Two agents in the basic 15 m x 15 m indoor scene (paper section 4.4, first experiment): what
# `make run` shows. Agent 0 drives one full lap of the corridor ring counter-clockwise (135 s) and
# re-enters its first corridor; agent 1 starts 5 m behind it, follows it east along the south
# corridor (from about 20 s it sees what agent 0 saw 15-20 s earlier: inter-agent loops tie its map
# into agent 0's frame), crosses the central room northwards and comes back down the west corridor
# (its loop takes 110 s). Together they see the ring and the room. Unconstrained network: the
# paper's measured 0.25 ms uplink and 0.06 ms ACK delay through one 100 Mbit/s relay.
name: basic_2agents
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
    - name: follower
      waypoints_m: [[-5.25, 0.0], [-5.25, -5.25], [0.0, -5.25], [0.0, 5.25], [-5.25, 5.25], [-5.25, 0.0]]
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
