# Paper Fig. 11 (one uplink outage of t seconds from 5 s), 2 agents, basic scene, the same 60 s of
# frames as the other communication sweeps (one cached recording); the 60 s outage outlasts the
# replay and the queue drains afterwards (drain_s: 40).
name: outage
experiment: outage
base: ../basic_2agents.yaml
set: {source: world, duration_s: 60, drain_s: 40}
axes:
  link.uplink.outages.windows_s:
    name: outage_s
    values: [[], [[5, 10]], [[5, 15]], [[5, 20]], [[5, 35]], [[5, 65]]]
    labels: [0, 5, 10, 15, 30, 60]
