name: golden_loss_bernoulli
seed: 7
duration_s: 30
agents: 2
link: {uplink: {bandwidth_mbps: 50, loss: {model: bernoulli, rate: 0.2}}, downlink: {loss: {model: bernoulli, rate: 0.05}}}
