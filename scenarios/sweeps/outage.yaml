# Paper Fig. 11 (one uplink outage of t seconds from 10 s), 2 agents, basic scene; 90 s of frames so
# that the 60 s outage ends before the replay does, then up to 30 s of drain.
name: outage
experiment: outage
base: ../basic_2agents.yaml
set: {duration_s: 90}
axes:
  link.uplink.outages.windows_s:
    name: outage_s
    values: [[], [[10, 15]], [[10, 20]], [[10, 25]], [[10, 40]], [[10, 70]]]
    labels: [0, 5, 10, 15, 30, 60]
