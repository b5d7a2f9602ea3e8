# A corridor of 12 x 2.4 m with a room beside it, joined by an open door 0.9 m
# wide: sonar cones that pass the doorway see into the room, cones that meet
# the corridor wall beside it at a grazing angle lose their echo.
name: corridor
wall_thickness: 0.12
walls:
  - {from: [0.0, 0.0], to: [12.0, 0.0], thickness: 0.2}
  - {from: [12.0, 0.0], to: [12.0, 6.0], thickness: 0.2}
  - {from: [12.0, 6.0], to: [0.0, 6.0], thickness: 0.2}
  - {from: [0.0, 6.0], to: [0.0, 0.0], thickness: 0.2}
  # the corridor's upper wall, with the open door at x = 5.55 .. 6.45
  - {from: [0.0, 2.4], to: [5.55, 2.4]}
  - {from: [6.45, 2.4], to: [12.0, 2.4]}
  # the room above is closed at x = 9: a store room behind it
  - {from: [9.0, 2.4], to: [9.0, 6.0]}
boxes:
  - {center: [3.0, 4.8], size: [1.6, 0.7]}   # a shelf in the room
start: [1.0, 1.2, 0.0]
