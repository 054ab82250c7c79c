# two-room-v0 as a file: two 1 m x 1 m rooms in a row sharing a wall; the first door 0.25 m right of the
# shared wall's middle, the second 0.25 m left of the far wall's. Goals, in order: the whole body inside the
# second room, then beyond its far wall.
id: two-room
description: "Two rooms in a row: pass the door into the second room, then the second room's door."
time_limit: 1000
max_robots: 4
wall: {height: 0.5, thickness: 0.02}
rooms:
  - {name: a_, size: [1.0, 1.0]}
  - {name: b_, size: [1.0, 1.0], centre: [0.0, 1.02], omit: [south]}
doors:
  - {room: 0, wall: north, offset: 0.25, width: 0.22}
  - {room: 1, wall: north, offset: -0.25, width: 0.22}
start_regions: [[-0.5, -0.5, 0.5, 0.0]]
goals:
  - [-0.5, 0.52, 0.5, 1.52]
  - [-10.5, 1.54, 10.5, 11.54]
bounds: [-0.52, -0.52, 0.52, 2.04]
