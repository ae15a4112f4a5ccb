name: golden_corrupt_retry_cap
seed: 7
duration_s: 30
synthetic: {arrival: poisson, size_distribution: lognormal, std_size_mb: 0.1}
link: {uplink: {bandwidth_mbps: 30, corrupt_rate: 0.3, loss: {model: bernoulli, rate: 0.2}}}
protocol: {max_retries: 1}
