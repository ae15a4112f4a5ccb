name: golden_trace_mahimahi
seed: 7
duration_s: 30
agents: 2
link: {uplink: {trace: {format: mahimahi, path: ../shared/data/traces/mahimahi/TMobile-LTE-short.up}}}
