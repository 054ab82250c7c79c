# arena-v0 as a file: a 3 m x 3 m enclosure for up to 16 robots, one 0.22 m door centred in the north wall and
# an outer wall 0.5 m beyond it (open at both ends); start in the half away from the door.
id: arena
description: A 3 m x 3 m enclosure for up to 16 robots, one door, an outer wall beyond it.
time_limit: 1000
max_robots: 16
wall: {height: 0.5, thickness: 0.02}
rooms:
  - {size: [3.0, 3.0]}
doors:
  - {wall: north, offset: 0.0, width: 0.22}
walls:
  - {name: outer_wall, box: [0.0, 2.03, 3.04, 0.02]}
start_regions: [[-1.5, -1.5, 1.5, 0.0]]
goals: [[-11.5, 1.52, 11.5, 2.02]]
bounds: [-2.02, -1.52, 2.02, 2.04]
