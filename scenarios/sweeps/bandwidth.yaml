# Paper Fig. 8: cloud APE RMSE and cloud/input keyframe ratio vs uplink bandwidth, 2 agents in the
# basic scene for the scenario's whole 150 s (a lap of the ring each: the frames the maps and the
# stress test render anyway); both agents share one uplink cell (one communication node, as in the
# paper). The frontend's keyframe stream is replayed from the system layer's cache, so only the
# network and the cloud run again per point. drain_s 2: the ratio counts what reached the cloud by the
# end of the replay, as the paper's does (a long drain would let every queued keyframe through).
name: bandwidth
experiment: bandwidth
base: ../basic_2agents.yaml
set: {source: world, drain_s: 2, link.agents_per_cell: 2}
axes:
  link.uplink.bandwidth_mbps: [100, 50, 30, 20, 15, 10, 5, 2, 1, 0.5, 0.25]
