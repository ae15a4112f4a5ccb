name: golden_bandwidth
seed: 7
duration_s: 30
agents: 2
link: {uplink: {bandwidth_mbps: 5}}
