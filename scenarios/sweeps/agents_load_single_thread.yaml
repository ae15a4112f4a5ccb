# The agents_load sweep (issue 13) with the paper's single-thread cloud: one callback queue decodes,
# inserts, runs the backend and only then ACKs each keyframe (`cloud.ack_order: after_backend`), so once
# the backend saturates the ACKs wait behind its backlog, the edges' windows fill and Q_t grows. The
# second series of the agents figure beside agents_load.yaml (ACK right after insert, Q_t stays 1).
# 2 cloud cores only: the backend is one thread either way (8 cores barely moved it in agents_load).
name: agents_load_single_thread
experiment: agents_load
base: ../basic_3agents.yaml
set:
  source: world
  duration_s: 30
  drain_s: 60
  robot_replay: {stagger_s: 4}
  link.agents_per_cell: null
  backend.reconstruct_after_loop: false
axes:
  agents: [1, 2, 3, 6, 12]
  cloud.cores: [2]
  cloud.ack_order: [after_backend]
