name: golden_outage_random
seed: 7
duration_s: 60
link: {uplink: {bandwidth_mbps: 20, outages: {random: {mean_on_s: 10, mean_off_s: 3}}}}
