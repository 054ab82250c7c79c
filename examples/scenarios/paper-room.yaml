# The paper's room (paper §1.1), the same arena as one-door-v0: 1 m x 1 m inside, walls 0.5 m high and
# 0.02 m thick, one 0.22 m door centred in the north wall; start in region B (y < 0).
id: paper-room
description: The paper's 1 m x 1 m enclosure with one 0.22 m door; start in the half away from it.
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
