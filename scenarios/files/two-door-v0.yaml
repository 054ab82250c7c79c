# two-door-v0 as a file: the paper's enclosure with two 0.22 m doors in the north wall, 0.25 m either side of
# its middle, opening into a corridor 0.4 m deep, as wide as the room and closed at both ends.
id: two-door
description: The paper's enclosure with two 0.22 m doors opening into a closed corridor.
time_limit: 1000
max_robots: 4
wall: {height: 0.5, thickness: 0.02}
rooms:
  - {size: [1.0, 1.0]}
  - {name: corridor_, size: [1.0, 0.4], centre: [0.0, 0.72], omit: [south]}
doors:
  - {wall: north, offset: -0.25, width: 0.22}
  - {wall: north, offset: 0.25, width: 0.22}
start_regions: [[-0.5, -0.5, 0.5, 0.0]]
goals: [[-0.5, 0.52, 0.5, 0.92]]
bounds: [-0.52, -0.52, 0.52, 0.94]
