name: golden_loss_gilbert_elliott_packet
seed: 7
duration_s: 30
link: {uplink: {bandwidth_mbps: 50, loss_unit: packet, loss: {model: gilbert_elliott, p: 0.0005, r: 0.2}}}
