name: golden_jitter_paretonormal_normal
seed: 7
duration_s: 30
link:
  uplink: {bandwidth_mbps: 20, delay_ms: 300, jitter_ms: 100, jitter_distribution: paretonormal}
  downlink: {delay_ms: 50, jitter_ms: 20, jitter_distribution: normal}
