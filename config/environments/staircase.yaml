# Two floors (8 × 6 m, 3 m high) joined by a stair. The upper floor's concrete slab
# (0.3 m) leaves a 3 × 6 m stairwell open at x < 3; the stair flight (four concrete
# blocks) climbs along y at x < 1.2. Anchors are bounded to the stairwell's three walls,
# from 0.3 m above the ground floor to 6.0 m. The trajectory walks along the ground
# floor, up the stair and along the upper floor, the tag 1.5 m above the floor or step.
name: staircase
frame_id: map
rooms:
  - {name: ground_floor, min: [0.0, 0.0, 0.0], max: [8.0, 6.0, 3.0]}
  - {name: stairwell, min: [0.0, 0.0, 3.0], max: [3.0, 6.0, 3.3]}
  - {name: upper_floor, min: [0.0, 0.0, 3.3], max: [8.0, 6.0, 6.3]}
walls:
  - {name: upper_floor_slab, min: [3.0, 0.0, 3.0], max: [8.0, 6.0, 3.3]}
obstacles:
  - {name: stair_block_1, min: [0.0, 0.5, 0.0], max: [1.2, 1.75, 0.825], material: concrete_wall}
  - {name: stair_block_2, min: [0.0, 1.75, 0.0], max: [1.2, 3.0, 1.65], material: concrete_wall}
  - {name: stair_block_3, min: [0.0, 3.0, 0.0], max: [1.2, 4.25, 2.475], material: concrete_wall}
  - {name: stair_block_4, min: [0.0, 4.25, 0.0], max: [1.2, 5.5, 3.0], material: concrete_wall}
mounting:
  - {name: stairwell_west, kind: wall, from: [0.1, 0.1], to: [0.1, 5.9], z: [0.3, 6.0], spacing_m: 0.5,
     clearance_m: 0.1}
  - {name: stairwell_south, kind: wall, from: [0.1, 0.1], to: [2.9, 0.1], z: [0.3, 6.0], spacing_m: 0.5,
     clearance_m: 0.1}
  - {name: stairwell_north, kind: wall, from: [0.1, 5.9], to: [2.9, 5.9], z: [0.3, 6.0], spacing_m: 0.5,
     clearance_m: 0.1}
samples:
  walk:
    kind: trajectory
    waypoints: [[6.0, 0.5, 1.5], [0.6, 0.3, 1.5], [0.6, 5.5, 4.8], [6.0, 5.5, 4.8]]
    spacing_m: 0.5
default_samples: walk
