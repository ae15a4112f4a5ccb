# The cloud under the load of many agents (issue 13; paper section 4.4's "aggregation pressure"):
# 1 to 24 SLAM agents in the basic scene, the cloud with 2 or 8 cores. Beyond the scene's three robots,
# agent k replays robot (k mod 3)'s recording, its camera starting 4 s x (k // 3) later (it passes every
# place its robot passed, 4 s behind, so it closes loops with it as a robot on the same route would).
# Every agent has its own 100 Mbit/s uplink, so the network never limits: what grows is the cloud's
# work (decoding, a keyframe database and a pose graph that grow with agents x time, loop verification,
# batch optimisations after loops). Runnable on Dask: `slamsim sweep agents_load.yaml --cluster ADDRESS`.
name: agents_load
experiment: agents_load
base: ../basic_3agents.yaml
set:
  source: world
  duration_s: 30
  drain_s: 60
  robot_replay: {stagger_s: 4}
  link.agents_per_cell: null
  backend.reconstruct_after_loop: false
# (24 agents belong on this axis for the paper's question; each such point costs 25 min or more of CPU
# here, so `make figures` stops at 12, past the knee at about 6 agents: add 24 for a longer run.)
axes:
  agents: [1, 2, 3, 6, 12]
  cloud.cores: [2, 8]
