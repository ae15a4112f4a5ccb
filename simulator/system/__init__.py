"""SimPy processes: edge agents, cloud server, compute-time and memory models, wiring."""
