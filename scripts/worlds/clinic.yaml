# A 20 x 14 m floor made for checking the pose corrector on a building no default was tuned on:
# rooms round a central block, a corridor that loops, a wall at 30 deg, pillars and a waiting
# area of benches.
name: clinic
wall_thickness: 0.12
walls:
  # outer walls
  - {from: [0.0, 0.0], to: [20.0, 0.0], thickness: 0.2}
  - {from: [20.0, 0.0], to: [20.0, 14.0], thickness: 0.2}
  - {from: [20.0, 14.0], to: [0.0, 14.0], thickness: 0.2}
  - {from: [0.0, 14.0], to: [0.0, 0.0], thickness: 0.2}
  # the central block (x 5 .. 15, y 4 .. 10), two rooms with doors onto the corridor round it
  - {from: [5.0, 4.0], to: [8.0, 4.0]}
  - {from: [9.1, 4.0], to: [15.0, 4.0]}
  - {from: [15.0, 4.0], to: [15.0, 10.0]}
  - {from: [15.0, 10.0], to: [11.9, 10.0]}
  - {from: [10.8, 10.0], to: [5.0, 10.0]}
  - {from: [5.0, 10.0], to: [5.0, 4.0]}
  - {from: [10.0, 4.0], to: [10.0, 10.0]}
  # rooms along the south wall, doors to the corridor
  - {from: [6.5, 0.0], to: [6.5, 2.0]}
  - {from: [13.5, 0.0], to: [13.5, 2.0]}
  # a wall at 30 deg closing the north-east corner off
  - {from: [16.5, 14.0], to: [20.0, 12.0]}
  # a partition in the north-west room
  - {from: [0.0, 11.5], to: [2.5, 11.5]}
boxes:
  - {center: [2.0, 6.0], size: [0.5, 2.4]}           # benches in the waiting area
  - {center: [3.4, 6.0], size: [0.5, 2.4]}
  - {center: [7.5, 7.0], size: [1.4, 0.8], yaw: 0.4}  # a desk in the west room
  - {center: [12.5, 6.0], size: [0.8, 1.8]}           # a bed in the east room
  - {center: [17.5, 2.0], size: [1.2, 0.6]}
circles:
  - {center: [10.0, 12.0], radius: 0.25}             # pillars in the north corridor
  - {center: [17.5, 7.0], radius: 0.25}
start: [2.5, 2.0, 0.0]
