# A corridor with two doors: from a 1.6 m x 0.6 m room through a door at its west end into a corridor 0.4 m
# deep above it, along the corridor and out through a door at its east end. Goals in order: the whole body in
# the corridor, then beyond its far wall.
id: corridor-two-doors
description: A room, a door at its west end into a corridor, a door at the corridor's east end.
time_limit: 1000
max_robots: 4
rooms:
  - {name: room_, size: [1.6, 0.6]}
  - {name: corridor_, size: [1.6, 0.4], centre: [0.0, 0.52], omit: [south]}
doors:
  - {room: 0, wall: north, offset: -0.6, width: 0.22}
  - {room: 1, wall: north, offset: 0.6, width: 0.22}
start_regions: [[-0.8, -0.3, 0.8, 0.3]]
goals:
  - [-0.8, 0.32, 0.8, 0.72]
  - [-10.8, 0.74, 10.8, 10.74]
bounds: [-0.82, -0.32, 0.82, 1.24]
