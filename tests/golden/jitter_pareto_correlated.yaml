name: golden_jitter_pareto_correlated
seed: 7
duration_s: 30
link: {uplink: {delay_ms: 300, jitter_ms: 400, jitter_distribution: pareto, jitter_correlation: 0.25}}
