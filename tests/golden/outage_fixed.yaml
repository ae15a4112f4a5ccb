name: golden_outage_fixed
seed: 7
duration_s: 60
link: {uplink: {bandwidth_mbps: 20, outages: {windows_s: [[10, 40]]}}}
protocol: {ack_timeout_ms: 1000, max_timeout_ms: 4000}
