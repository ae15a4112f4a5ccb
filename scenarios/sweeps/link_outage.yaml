# Paper Fig. 11, link-only: one uplink outage of t seconds starting at 20 s (keyframes keep coming,
# Q_t grows by about 1.9 t per agent, then drains). 120 s of keyframes + up to 30 s of drain.
name: link_outage
experiment: outage
base: ../link/baseline_2agents.yaml
set: {duration_s: 120}
axes:
  link.uplink.outages.windows_s:
    name: outage_s
    values: [[], [[20, 25]], [[20, 30]], [[20, 35]], [[20, 50]], [[20, 80]]]
    labels: [0, 5, 10, 15, 30, 60]
