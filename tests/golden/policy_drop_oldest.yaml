name: golden_policy_drop_oldest
seed: 7
duration_s: 30
link: {uplink: {bandwidth_mbps: 2}}
protocol: {budget_mb: 3, policy: drop_oldest}
