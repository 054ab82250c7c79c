# swarm-v0 as a file: a 3 m x 3 m enclosure for up to 64 robots, three 0.22 m doors spread evenly along the
# north wall (x = -0.75, 0, +0.75 m) and an outer wall 0.5 m beyond; start in the southern two thirds.
id: swarm
description: A 3 m x 3 m enclosure for up to 64 robots, three doors north, an outer wall beyond them.
time_limit: 1000
max_robots: 64
wall: {height: 0.5, thickness: 0.02}
rooms:
  - {size: [3.0, 3.0]}
doors:
  - {wall: north, offset: -0.75, width: 0.22}
  - {wall: north, offset: 0.0, width: 0.22}
  - {wall: north, offset: 0.75, width: 0.22}
walls:
  - {name: outer_wall, box: [0.0, 2.03, 3.04, 0.02]}
start_regions: [[-1.5, -1.5, 1.5, 0.5]]
goals: [[-11.5, 1.52, 11.5, 2.02]]
bounds: [-2.02, -1.52, 2.02, 2.04]
