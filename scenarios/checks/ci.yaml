# Q_t bound and no-loss regression checks run by `make test` (tests/experiment/test_checks.py).
# Bounds are derived from each scenario (see simulator/experiment/checks.py) unless q_bound is given.
description: link-only checks of the upload-ACK-release invariants (a few seconds in total)
checks:
  - name: baseline
    scenario: ../link/baseline_2agents.yaml
    overrides: {memory.budget_mb: 200}
  - name: outage_10s
    scenario: ../link/baseline_2agents.yaml
    overrides: {link.uplink.outages.windows_s: [[20, 30]], memory.budget_mb: 200}
  - name: outage_60s
    scenario: ../link/baseline_2agents.yaml
    overrides: {duration_s: 120, link.uplink.outages.windows_s: [[20, 80]], memory.budget_mb: 200}
  - name: ack_outage_15s
    scenario: ../link/baseline_2agents.yaml
    overrides: {link.downlink.outages.windows_s: [[10, 25]]}
  - name: delay_1000ms
    scenario: ../link/baseline_2agents.yaml
    overrides: {link.uplink.delay_ms: 1000}
  - name: jitter_300_600ms
    scenario: ../link/baseline_2agents.yaml
    overrides: {link.uplink.delay_ms: 300, link.uplink.jitter_ms: 600}
  - name: loss_20pct
    scenario: ../link/baseline_2agents.yaml
    overrides: {link.uplink.loss: {model: bernoulli, rate: 0.2}}
  - name: shared_cell_4agents_20mbps
    scenario: ../link/baseline_2agents.yaml
    overrides: {agents: 4, link.agents_per_cell: 2, link.uplink.bandwidth_mbps: 20}
  - name: adaptive_timeout_loss_10pct_delay_300ms
    scenario: ../link/baseline_2agents.yaml
    overrides: {protocol.ack_timeout_mode: adaptive, link.uplink.delay_ms: 300, link.uplink.loss: {model: bernoulli, rate: 0.1}}
  - name: fleet_100agents
    scenario: ../link/fleet_100agents.yaml
    overrides: {duration_s: 30}
    q_bound: 30  # Poisson arrivals: the derived bound holds for the mean rate only, so a stated one
