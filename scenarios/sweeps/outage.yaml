# Paper Fig. 11 (one uplink outage of t seconds from 5 s), 2 agents, basic scene, the scenario's
# 150 s (the frames of the other communication sweeps): the longest outage (5-65 s) ends 85 s before
# the replay does, and the queue it built drains while the robots go on (then the scenario's drain_s).
name: outage
experiment: outage
base: ../basic_2agents.yaml
set: {source: world}
axes:
  link.uplink.outages.windows_s:
    name: outage_s
    values: [[], [[5, 10]], [[5, 15]], [[5, 20]], [[5, 35]], [[5, 65]]]
    labels: [0, 5, 10, 15, 30, 60]
