# Three agents in the extended 25 m x 52 m indoor scene: extended_2agents' two block loops (same paths,
# same frames) plus agent 2, which follows them into the hall, turns south through the southern
# block's rooms (in by the north door, out by the west door), drives up the west corridor behind
# agent 1 and crosses the northern block's rooms west to east: the rooms neither of the others sees.
name: extended_3agents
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
    - name: rooms
      waypoints_m: [[9.25, -5.0], [9.25, 0.0], [0.0, 0.0], [0.0, -11.0], [-4.0, -11.0], [-4.0, -13.0], [-9.25, -13.0],
                    [-9.25, 13.0], [-4.0, 13.0], [-4.0, 11.0], [4.0, 11.0], [4.0, 13.0], [9.25, 13.0], [9.25, -5.0]]
      speed_mps: 0.5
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
backend: {max_range_m: 8.0, z_min_m: 0.1}  # the sensor's range: the wide corridors' side walls are 3.3-4 m to the side
