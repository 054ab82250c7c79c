# An L-shaped room: 1.4 m x 1.4 m outside walls with its north-east quarter walled off (a polyline), so the
# room is an L. The robots start in the east arm; the door is in the north wall of the west arm, out of sight
# from most starts: a robot must turn the inner corner to see it.
id: l-room
description: An L-shaped room; start in the east arm, the door at the end of the west arm.
time_limit: 1000
max_robots: 4
rooms:
  - {size: [1.4, 1.4]}
doors:
  - {wall: north, offset: -0.35, width: 0.22}
walls:
  - {name: inner, polyline: [[0.0, 0.7], [0.0, 0.0], [0.7, 0.0]], thickness: 0.02}
start_regions: [[0.02, -0.7, 0.7, -0.02]]
goals: [[-10.7, 0.72, 10.7, 10.72]]
bounds: [-0.72, -0.72, 0.72, 1.22]
