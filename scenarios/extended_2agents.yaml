# Two agents in the extended 25 m x 52 m indoor scene (paper section 4.4, scaled-up experiment).
# Agent 0 loops around the southern block, agent 1 around the northern block; both cross the central
# hall westwards along y = 0 (shared views), and each revisits its start.
name: extended_2agents
duration_s: 240.0
seed: 1
world:
  scene: extended
  camera: {width: 640, height: 480, rate_hz: 10.0, mount: {height_m: 0.45, pitch_deg: 5.0}}
  depth_noise: {enabled: true, k_per_m: 0.0014}
  rgb_noise: {enabled: false}
  robots:
    - name: south
      waypoints_m: [[-9.25, -22.0], [9.25, -22.0], [9.25, 0.0], [-9.25, 0.0], [-9.25, -22.0]]
      speed_mps: 0.45
      turn_rate_dps: 30.0
    - name: north
      waypoints_m: [[9.25, 22.0], [9.25, 0.0], [-9.25, 0.0], [-9.25, 22.0], [9.25, 22.0]]
      speed_mps: 0.45
      turn_rate_dps: 30.0
