# A door near a corner with deep jambs: the paper's room with its 0.22 m door 0.05 m from the north-east
# corner and two jambs 0.15 m deep standing into the room either side of it, so the robot must line up with
# a passage that the east wall crowds.
id: corner-jambs
description: The paper's room, the door 0.05 m from the north-east corner between 0.15 m deep jambs.
time_limit: 1000
max_robots: 4
rooms:
  - {size: [1.0, 1.0]}
doors:
  - {wall: north, offset: 0.34, width: 0.22}
walls:
  - {name: jamb_left, box: [0.22, 0.425, 0.02, 0.15], kind: door_frame}
  - {name: jamb_right, box: [0.46, 0.425, 0.02, 0.15], kind: door_frame}
start_regions: [[-0.5, -0.5, 0.5, 0.0]]
goals: [[-10.5, 0.52, 10.5, 10.52]]
bounds: [-0.52, -0.52, 0.52, 1.02]
