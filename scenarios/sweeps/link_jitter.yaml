# Paper Fig. 9 (jitter), link-only: uplink delay 300 ms +/- J, uniform on [300 - J, 300 + J) (netem
# semantics; the rate limit keeps packet order, delays below 0 are clipped at 0).
name: link_jitter
experiment: jitter
base: ../link/baseline_2agents.yaml
set: {duration_s: 60, link.uplink.delay_ms: 300}
axes:
  link.uplink.jitter_ms: [100, 200, 400, 600]
