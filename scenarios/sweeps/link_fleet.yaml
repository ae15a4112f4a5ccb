# Scale: 100 link-only agents sharing uplink cells of 100 Mbit/s; more agents per cell raise the offered
# load per cell (10 x 7.6 = 76 Mbit/s ... 20 x 7.6 = 152 Mbit/s, beyond capacity).
name: link_fleet
experiment: scale
base: ../link/fleet_100agents.yaml
axes:
  link.agents_per_cell: [5, 10, 20]
