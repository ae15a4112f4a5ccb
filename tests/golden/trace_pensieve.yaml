name: golden_trace_pensieve
seed: 7
duration_s: 30
link: {uplink: {trace: {format: pensieve, path: ../shared/data/traces/hsdpa/norway_bus_1}}}
