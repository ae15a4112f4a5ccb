name: golden_policy_drop_newest_count_cap
seed: 7
duration_s: 30
link: {uplink: {bandwidth_mbps: 2}}
protocol: {max_queue_keyframes: 5, policy: drop_newest}
