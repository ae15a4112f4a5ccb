# Extended indoor scene (paper section 4.4): 25 m x 52 m (1300 m^2), origin at the centre, z up.
# Two walled blocks of rooms (south: y in [-18, -8], north: y in [8, 18], x in [-6, 6]) with doors,
# ringed by 6.5-8 m wide corridors and separated by a 16 m central hall with two rows of pillars.
# Robots loop around the blocks (corridor centre lines x = +-9.25, y = +-22, and the hall at y = 0).
name: extended
size_m: [25.0, 52.0]
texture_seed: 2552
texture_px_per_m: 70
floor_px_per_m: 30
tile_m: 2.5
wall_height_m: 3.0
wall_thickness_m: 0.2
outer_walls: true
ceiling: false
walls:
  # south block: outer walls with doors in the middle of every side, and two inner partitions
  - {from_m: [-6.1, -18.0], to_m: [-1.0, -18.0]}
  - {from_m: [1.0, -18.0], to_m: [6.1, -18.0]}
  - {from_m: [-6.1, -8.0], to_m: [-1.0, -8.0]}
  - {from_m: [1.0, -8.0], to_m: [6.1, -8.0]}
  - {from_m: [-6.0, -18.0], to_m: [-6.0, -14.0]}
  - {from_m: [-6.0, -12.0], to_m: [-6.0, -8.0]}
  - {from_m: [6.0, -18.0], to_m: [6.0, -14.0]}
  - {from_m: [6.0, -12.0], to_m: [6.0, -8.0]}
  - {from_m: [-2.0, -13.0], to_m: [2.0, -13.0], height_m: 2.0}
  - {from_m: [0.0, -18.0], to_m: [0.0, -15.5], height_m: 2.0}
  # north block, the same plan rotated by 180 degrees
  - {from_m: [-6.1, 18.0], to_m: [-1.0, 18.0]}
  - {from_m: [1.0, 18.0], to_m: [6.1, 18.0]}
  - {from_m: [-6.1, 8.0], to_m: [-1.0, 8.0]}
  - {from_m: [1.0, 8.0], to_m: [6.1, 8.0]}
  - {from_m: [-6.0, 18.0], to_m: [-6.0, 14.0]}
  - {from_m: [-6.0, 12.0], to_m: [-6.0, 8.0]}
  - {from_m: [6.0, 18.0], to_m: [6.0, 14.0]}
  - {from_m: [6.0, 12.0], to_m: [6.0, 8.0]}
  - {from_m: [-2.0, 13.0], to_m: [2.0, 13.0], height_m: 2.0}
  - {from_m: [0.0, 18.0], to_m: [0.0, 15.5], height_m: 2.0}
  # spur walls from the outer walls into the corridors
  - {from_m: [12.5, -12.0], to_m: [11.0, -12.0]}
  - {from_m: [12.5, 13.0], to_m: [11.0, 13.0], height_m: 2.0}
  - {from_m: [-12.5, -15.0], to_m: [-11.0, -15.0], height_m: 2.0}
  - {from_m: [-12.5, 11.0], to_m: [-11.0, 11.0]}
  - {from_m: [-4.0, -26.0], to_m: [-4.0, -24.5]}
  - {from_m: [5.0, 26.0], to_m: [5.0, 24.5], height_m: 2.2}
boxes:
  # shelves along the corridors
  - {center_m: [11.9, -4.0], size_m: [0.6, 3.0, 1.8]}
  - {center_m: [-11.9, 4.5], size_m: [0.6, 3.5, 1.6]}
  - {center_m: [0.0, -25.4], size_m: [3.0, 0.6, 1.4]}
  - {center_m: [-2.0, 25.4], size_m: [3.5, 0.6, 1.8]}
  # crates and cabinets
  - {center_m: [11.6, -20.0], size_m: [1.0, 1.0, 1.0], yaw_deg: 15}
  - {center_m: [-11.6, 19.5], size_m: [0.9, 1.2, 0.8]}
  - {center_m: [-11.7, -24.8], size_m: [0.8, 0.8, 1.2]}
  - {center_m: [11.6, 24.9], size_m: [0.8, 0.8, 0.6]}
  - {center_m: [7.2, -24.6], size_m: [1.4, 0.7, 0.9], yaw_deg: -10}
  - {center_m: [-7.0, 24.5], size_m: [1.2, 0.8, 1.1], yaw_deg: 25}
  # hall furniture (robots drive along y = 0)
  - {center_m: [-6.0, 6.5], size_m: [2.0, 0.8, 0.75]}
  - {center_m: [6.0, -6.5], size_m: [2.0, 0.8, 0.75]}
  - {center_m: [0.0, 6.2], size_m: [0.8, 0.8, 1.3], yaw_deg: 45}
  - {center_m: [1.5, -6.3], size_m: [0.6, 0.6, 0.6]}
  # inside the blocks (seen through the doors)
  - {center_m: [-3.5, -16.0], size_m: [1.5, 0.8, 0.8]}
  - {center_m: [3.5, -10.0], size_m: [0.7, 0.7, 1.6]}
  - {center_m: [3.5, 16.0], size_m: [1.5, 0.8, 0.8]}
  - {center_m: [-3.5, 10.0], size_m: [0.7, 0.7, 1.6]}
cylinders:
  # two rows of hall pillars
  - {center_m: [-8.0, 4.5], radius_m: 0.3, height_m: 3.0}
  - {center_m: [-3.0, 4.5], radius_m: 0.3, height_m: 3.0}
  - {center_m: [3.0, 4.5], radius_m: 0.3, height_m: 3.0}
  - {center_m: [8.0, 4.5], radius_m: 0.3, height_m: 3.0}
  - {center_m: [-8.0, -4.5], radius_m: 0.3, height_m: 3.0}
  - {center_m: [-3.0, -4.5], radius_m: 0.3, height_m: 3.0}
  - {center_m: [3.0, -4.5], radius_m: 0.3, height_m: 3.0}
  - {center_m: [8.0, -4.5], radius_m: 0.3, height_m: 3.0}
  # tanks and bins in the corridors
  - {center_m: [11.5, 8.0], radius_m: 0.6, height_m: 1.5}
  - {center_m: [-11.6, -8.0], radius_m: 0.5, height_m: 1.0}
  - {center_m: [4.0, -24.9], radius_m: 0.4, height_m: 0.9}
  - {center_m: [-5.0, 24.8], radius_m: 0.45, height_m: 1.2}
  - {center_m: [7.2, 19.5], radius_m: 0.35, height_m: 2.0}
  - {center_m: [-7.2, -19.5], radius_m: 0.35, height_m: 2.0}
spheres:
  - {center_m: [11.6, -20.0, 1.35], radius_m: 0.35}
  - {center_m: [-10.8, 0.0, 0.5], radius_m: 0.5}
  - {center_m: [10.8, 16.0, 0.4], radius_m: 0.4}
  - {center_m: [-3.0, -10.0, 0.4], radius_m: 0.4}
boards:
  # display boards facing along the corridor the robots drive, so they are seen ahead
  - {center_m: [-4.0, -24.2], width_m: 1.4, height_m: 1.0, yaw_deg: 0}
  - {center_m: [5.5, -24.3], width_m: 1.2, height_m: 0.9, yaw_deg: 0}
  - {center_m: [11.3, -16.0], width_m: 1.4, height_m: 1.0, yaw_deg: 90}
  - {center_m: [11.3, 4.0], width_m: 1.2, height_m: 0.9, yaw_deg: 90}
  - {center_m: [11.3, 19.0], width_m: 1.2, height_m: 1.0, yaw_deg: 90}
  - {center_m: [-11.3, -19.0], width_m: 1.2, height_m: 1.0, yaw_deg: 90}
  - {center_m: [-11.3, -3.0], width_m: 1.4, height_m: 1.0, yaw_deg: 90}
  - {center_m: [-11.3, 16.0], width_m: 1.2, height_m: 0.9, yaw_deg: 90}
  - {center_m: [3.0, 24.3], width_m: 1.4, height_m: 1.0, yaw_deg: 0}
  - {center_m: [-6.5, 24.3], width_m: 1.2, height_m: 0.9, yaw_deg: 0}
  - {center_m: [-5.5, 2.3], width_m: 1.2, height_m: 0.9, yaw_deg: 0}
  - {center_m: [5.5, -2.3], width_m: 1.2, height_m: 0.9, yaw_deg: 0}
  - {center_m: [0.0, 2.6], width_m: 1.0, height_m: 0.8, yaw_deg: 0}
