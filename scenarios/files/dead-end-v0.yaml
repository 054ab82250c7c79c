# dead-end-v0 as a file: a U-shaped alcove in region B (0.3 m wide inside, 0.25 m deep), closed towards
# the door (its top at y = -0.05), open to the south.
id: dead-end
description: The paper's room with a U-shaped alcove in region B, closed towards the door.
time_limit: 1000
max_robots: 4
wall: {height: 0.5, thickness: 0.02}
rooms:
  - {size: [1.0, 1.0]}
doors:
  - {wall: north, offset: 0.0, width: 0.22}
start_regions: [[-0.5, -0.5, 0.5, 0.0]]
goals: [[-10.5, 0.52, 10.5, 10.52]]
bounds: [-0.52, -0.52, 0.52, 1.02]
walls:
  - {name: dead_end_top, box: [-0.18, -0.04, 0.34, 0.02], kind: obstacle}
  - {name: dead_end_left, box: [-0.34, -0.175, 0.02, 0.25], kind: obstacle}
  - {name: dead_end_right, box: [-0.02, -0.175, 0.02, 0.25], kind: obstacle}
