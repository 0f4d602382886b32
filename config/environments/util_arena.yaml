# The UTIL flight arena (utiasDSL/util-uwb-dataset): a 7.0 × 8.0 × 3.5 m flight space, no
# obstacles. The room is the hall the tripods stand in, slightly larger than the flight
# space, so that the surveyed 0426 constellation (config/anchors/util_0426.yaml, 8 anchors
# at 0.18 m and ~3.0 m) lies inside it:
#   placement evaluate --environment config/environments/util_arena.yaml \
#     --anchors config/anchors/util_0426.yaml --pairs ring --report out/util.json
name: util_arena
frame_id: map
rooms:
  - {name: arena, min: [-3.5, -4.6, 0.0], max: [4.5, 4.0, 3.5]}
mounting:
  - {name: arena_walls, kind: room_walls, room: arena, z: [0.15, 3.2], spacing_m: 0.5, clearance_m: 0.2}
  - {name: arena_ceiling, kind: ceiling, room: arena, spacing_m: 1.0, clearance_m: 0.2}
samples:
  flight_space:               # the 7.0 × 8.0 m flight space at 1.5 m
    kind: grid
    region: [-3.0, 4.0, -4.3, 3.7]
    height_m: 1.5
    resolution_m: 0.25
  flight_volume_corners:
    kind: points
    points: [[-2.5, -3.8, 0.5], [3.5, -3.8, 0.5], [3.5, 3.2, 0.5], [-2.5, 3.2, 0.5],
             [-2.5, -3.8, 2.5], [3.5, -3.8, 2.5], [3.5, 3.2, 2.5], [-2.5, 3.2, 2.5], [0.5, -0.3, 1.5]]
default_samples: flight_space
