# A room with a U-shaped dead end: 1.2 m x 1.2 m, the door centred in the north wall, and in the way a U of
# wall 0.6 m wide and 0.4 m deep, closed towards the door and open to the south. Robots start anywhere in
# the southern half, inside the U too, where heading for the door walks into the U's closed end.
id: u-dead-end
description: A 1.2 m room with a U-shaped dead end between the starts and the door.
time_limit: 1000
max_robots: 4
rooms:
  - {size: [1.2, 1.2]}
doors:
  - {wall: north, offset: 0.0, width: 0.22}
walls:
  - {name: u, polyline: [[-0.3, -0.2], [-0.3, 0.2], [0.3, 0.2], [0.3, -0.2]], thickness: 0.02, kind: obstacle}
start_regions: [[-0.6, -0.6, 0.6, 0.0]]
goals: [[-10.6, 0.62, 10.6, 10.62]]
bounds: [-0.62, -0.62, 0.62, 1.12]
