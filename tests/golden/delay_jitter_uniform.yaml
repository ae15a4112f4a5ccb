name: golden_delay_jitter_uniform
seed: 7
duration_s: 30
link: {uplink: {bandwidth_mbps: 50, delay_ms: 300, jitter_ms: 200}, downlink: {delay_ms: 300, jitter_ms: 200}}
