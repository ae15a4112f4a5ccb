name: golden_shared_cell
seed: 7
duration_s: 30
agents: 4
link: {uplink: {bandwidth_mbps: 10}, agents_per_cell: 2}
