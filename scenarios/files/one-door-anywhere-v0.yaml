# one-door-anywhere-v0 as a file: the paper's room, starting anywhere in it, facing anywhere.
id: one-door-anywhere
description: The paper's room, starting anywhere in it with any heading.
time_limit: 1000
max_robots: 4
wall: {height: 0.5, thickness: 0.02}
rooms:
  - {size: [1.0, 1.0]}
doors:
  - {wall: north, offset: 0.0, width: 0.22}
start_regions: [[-0.5, -0.5, 0.5, 0.5]]
goals: [[-10.5, 0.52, 10.5, 10.52]]
bounds: [-0.52, -0.52, 0.52, 1.02]
