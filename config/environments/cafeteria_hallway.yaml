# A cafeteria (12 × 10 m) joined to a narrow hallway (15.5 × 2 m) through a 2 m opening:
# 27.5 m end to end, 3 m high. Three metal obstacles stand where such rooms have them, by
# the walking route rather than tucked into far corners: a stainless serving counter
# (1.0 m high) and a drinks fridge at its end, 1.3 m beside the route through the
# cafeteria, and a vending machine against the hallway's south wall, leaving 1.25 m to
# pass. Anchors go on the rooms' boundary walls (0.3-2.8 m high). The trajectory runs
# from the cafeteria's centre to the hallway's end, 22 points 1 m apart at 1.2 m (the
# reference study needed 16 anchors in 8 pairs for a 20 cm average bound along it). Four more
# routes through the same space (a loop in the cafeteria, the hallway out and back, past the
# counter into the hallway, round the cafeteria's west side) give the emulated five-agent
# deployment one route each; `all_routes` designs for where people walk, all five alike.
name: cafeteria_hallway
frame_id: map
rooms:
  - {name: cafeteria, min: [0.0, 0.0, 0.0], max: [12.0, 10.0, 3.0]}
  - {name: hallway, min: [12.0, 4.0, 0.0], max: [27.5, 6.0, 3.0]}
walls:   # only where a link can leave the rooms; each lies outside the free space
  - {name: cafeteria_east_south, from: [12.1, -0.2], to: [12.1, 3.8], z: [0.0, 3.0], thickness_m: 0.2}
  - {name: cafeteria_east_north, from: [12.1, 6.2], to: [12.1, 10.2], z: [0.0, 3.0], thickness_m: 0.2}
  - {name: hallway_south, from: [12.0, 3.9], to: [27.7, 3.9], z: [0.0, 3.0], thickness_m: 0.2}
  - {name: hallway_north, from: [12.0, 6.1], to: [27.7, 6.1], z: [0.0, 3.0], thickness_m: 0.2}
obstacles:
  - {name: counter, min: [3.0, 6.3, 0.0], max: [9.0, 7.1, 1.0], material: metal}
  - {name: fridge, min: [9.2, 6.3, 0.0], max: [10.0, 7.1, 1.9], material: metal}
  - {name: vending_machine, min: [16.0, 4.0, 0.0], max: [17.0, 4.75, 1.8], material: metal}
mounting:
  - {name: cafeteria_walls, kind: room_walls, room: cafeteria, z: [0.3, 2.8], spacing_m: 0.5, clearance_m: 0.1}
  - {name: hallway_walls, kind: room_walls, room: hallway, z: [0.3, 2.8], spacing_m: 0.5, clearance_m: 0.1}
samples:
  trajectory:
    kind: trajectory
    waypoints: [[6.0, 5.0, 1.2], [27.0, 5.0, 1.2]]
    spacing_m: 1.0
  cafeteria_loop:
    kind: trajectory
    waypoints: [[2.0, 1.5, 1.2], [10.0, 1.5, 1.2], [10.0, 5.0, 1.2], [2.0, 5.0, 1.2], [2.0, 2.5, 1.2]]
    spacing_m: 1.0
  hallway_out_and_back:   # a small loop at the hallway's end: a walker turns round, not on the spot
    kind: trajectory
    waypoints: [[12.5, 5.0, 1.2], [25.5, 5.0, 1.2], [26.5, 4.5, 1.2], [27.0, 5.0, 1.2], [26.5, 5.5, 1.2],
                [25.5, 5.4, 1.2], [13.0, 5.4, 1.2]]
    spacing_m: 1.0
  counter_to_hallway:
    kind: trajectory
    waypoints: [[1.0, 8.5, 1.2], [11.0, 8.5, 1.2], [11.0, 5.0, 1.2], [20.0, 5.0, 1.2]]
    spacing_m: 1.0
  cafeteria_west:
    kind: trajectory
    waypoints: [[1.0, 9.0, 1.2], [1.0, 1.0, 1.2], [11.0, 1.0, 1.2], [11.0, 4.5, 1.2], [15.0, 4.9, 1.2]]
    spacing_m: 1.0
  all_routes:
    kind: union
    members: [trajectory, cafeteria_loop, hallway_out_and_back, counter_to_hallway, cafeteria_west]
  floor:
    kind: grid
    region: [0.0, 27.5, 0.0, 10.0]
    height_m: 1.2
    resolution_m: 0.5
default_samples: trajectory
