# deep-jambs-v0 as a file: two jambs 0.15 m deep stand into the room on both sides of the door.
id: deep-jambs
description: The paper's room with 0.15 m deep door jambs standing into the room.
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
walls:  # along the door's edges, from the wall's inner face into the room
  - {name: jamb_left, box: [-0.12, 0.425, 0.02, 0.15], kind: door_frame}
  - {name: jamb_right, box: [0.12, 0.425, 0.02, 0.15], kind: door_frame}
