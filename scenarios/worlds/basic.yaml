# Basic structured indoor scene (paper section 4.4): 15 m x 15 m, origin at the centre, z up.
# A central room (doors north and south) inside a ring of 4.4 m wide corridors, with display boards,
# spur walls and several kinds of obstacles (boxes, cylinders, spheres). Robots loop in the ring
# and cross the room.
name: basic
size_m: [15.0, 15.0]
texture_seed: 1501
texture_px_per_m: 80
floor_px_per_m: 40
tile_m: 2.0
wall_height_m: 2.5
wall_thickness_m: 0.2
outer_walls: true
ceiling: false
walls:
  # central room, x and y in [-3, 3], 1.6 m doors at x = 0 on the south and north sides
  - {from_m: [-3.1, -3.0], to_m: [-0.8, -3.0]}
  - {from_m: [0.8, -3.0], to_m: [3.1, -3.0]}
  - {from_m: [-3.1, 3.0], to_m: [-0.8, 3.0]}
  - {from_m: [0.8, 3.0], to_m: [3.1, 3.0]}
  - {from_m: [-3.0, -3.0], to_m: [-3.0, 3.0]}
  - {from_m: [3.0, -3.0], to_m: [3.0, 3.0]}
  # spur walls narrowing the east and west corridors
  - {from_m: [7.5, 0.0], to_m: [6.3, 0.0]}
  - {from_m: [-7.5, 1.5], to_m: [-6.3, 1.5], height_m: 1.8}
boxes:
  - {center_m: [-6.6, -6.6], size_m: [0.8, 0.8, 0.9]}
  - {center_m: [6.7, 6.7], size_m: [0.6, 1.0, 1.2], yaw_deg: 20}
  - {center_m: [3.8, -6.9], size_m: [1.2, 0.5, 0.7]}
  - {center_m: [-6.9, 3.8], size_m: [0.5, 1.5, 1.0]}
  - {center_m: [4.0, 6.9], size_m: [1.5, 0.4, 0.5]}
  - {center_m: [-1.9, 1.2], size_m: [1.0, 0.6, 0.75]}
  - {center_m: [1.8, -1.0], size_m: [0.5, 0.5, 1.4], yaw_deg: 30}
  - {center_m: [-1.6, -1.8], size_m: [0.7, 0.7, 0.4]}
cylinders:
  - {center_m: [-3.9, -3.9], radius_m: 0.25, height_m: 2.5}
  - {center_m: [3.9, 3.9], radius_m: 0.25, height_m: 2.5}
  - {center_m: [3.9, -3.9], radius_m: 0.3, height_m: 1.0}
  - {center_m: [-3.9, 3.9], radius_m: 0.2, height_m: 1.6}
  - {center_m: [1.6, 1.8], radius_m: 0.35, height_m: 0.8}
spheres:
  - {center_m: [-1.6, -1.8, 0.7], radius_m: 0.3}
  - {center_m: [6.7, -2.5, 0.3], radius_m: 0.3}
  - {center_m: [-2.5, 6.8, 0.35], radius_m: 0.35}
boards:
  # panels facing along the corridors, so a robot driving down a corridor sees them ahead
  - {center_m: [2.5, -6.8], width_m: 1.2, height_m: 0.9, yaw_deg: 0}
  - {center_m: [-2.5, 6.2], width_m: 1.0, height_m: 0.8, yaw_deg: 0}
  - {center_m: [-6.8, -2.0], width_m: 1.2, height_m: 0.9, yaw_deg: 90}
  - {center_m: [6.8, 2.5], width_m: 1.2, height_m: 0.9, yaw_deg: 90}
  - {center_m: [-2.6, -0.8], width_m: 1.0, height_m: 0.7, bottom_m: 0.6, yaw_deg: 0}
