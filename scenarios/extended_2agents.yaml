# Two agents in the extended 25 m x 52 m indoor scene (paper section 4.4, scaled-up experiment), one
# full pass: agent 0 loops around the southern block, agent 1 around the northern block (195 s and
# 200 s). Agent 0 starts at the east end of the central hall heading west; agent 1 comes down the
# east corridor and follows it along the hall about 23 s later (inter-agent loops from about 25 s),
# then each drives its block's far corridors and comes back to its start (intra-agent loops).
name: extended_2agents
duration_s: 210.0
seed: 1
source: world
drain_s: 30.0
world:
  scene: extended
  camera: {width: 640, height: 480, rate_hz: 10.0, mount: {height_m: 0.45, pitch_deg: 5.0}}
  depth_noise: {enabled: true, k_per_m: 0.0014}
  rgb_noise: {enabled: false}
  robots:
    - name: south
      waypoints_m: [[9.25, 0.0], [-9.25, 0.0], [-9.25, -22.0], [9.25, -22.0], [9.25, 0.0]]
      speed_mps: 0.45
      turn_rate_dps: 30.0
    - name: north
      waypoints_m: [[9.25, 9.0], [9.25, 0.0], [-9.25, 0.0], [-9.25, 22.0], [9.25, 22.0], [9.25, 9.0]]
      speed_mps: 0.45
      turn_rate_dps: 30.0
link:
  uplink: {bandwidth_mbps: 100, delay_ms: 0.25}
  downlink: {delay_ms: 0.06}
  agents_per_cell: 2  # one relay to the cloud, shared by all agents (the paper's setup)
protocol: {ack_timeout_ms: 1000, window: 4, budget_mb: 256, policy: drop_oldest}
edge: {cores: 2, speed: 1.0}
cloud: {cores: 8, speed: 1.0}
memory: {base_mb: 120}
frontend: {kf_translation_m: 0.16}  # ~1.9 keyframes/s at 0.35 m/s, the paper's baseline rate
backend: {max_range_m: 8.0, z_min_m: 0.1}  # the sensor's range: the wide corridors' side walls are 3.3-4 m to the side
