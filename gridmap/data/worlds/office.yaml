# An office floor of 16 x 10 m (metres, centre lines of walls): a corridor along
# the middle, three offices below it and two above with a meeting room, desks,
# a cabinet and two pillars in the corridor.
name: office
wall_thickness: 0.12
walls:
  # outer walls
  - {from: [0.0, 0.0], to: [16.0, 0.0], thickness: 0.2}
  - {from: [16.0, 0.0], to: [16.0, 10.0], thickness: 0.2}
  - {from: [16.0, 10.0], to: [0.0, 10.0], thickness: 0.2}
  - {from: [0.0, 10.0], to: [0.0, 0.0], thickness: 0.2}
  # corridor, y = 4 to 6; doorways 1.1 m wide
  - {from: [0.0, 4.0], to: [1.6, 4.0]}
  - {from: [2.7, 4.0], to: [6.9, 4.0]}
  - {from: [8.0, 4.0], to: [12.2, 4.0]}
  - {from: [13.3, 4.0], to: [16.0, 4.0]}
  - {from: [0.0, 6.0], to: [3.4, 6.0]}
  - {from: [4.5, 6.0], to: [10.9, 6.0]}
  - {from: [12.0, 6.0], to: [16.0, 6.0]}
  # offices below the corridor
  - {from: [5.3, 0.0], to: [5.3, 4.0]}
  - {from: [10.6, 0.0], to: [10.6, 4.0]}
  # above: an office and the meeting room
  - {from: [7.0, 6.0], to: [7.0, 10.0]}
boxes:
  - {center: [2.6, 1.1], size: [1.6, 0.8]}              # desk
  - {center: [8.0, 1.0], size: [1.4, 0.7], yaw: 0.3}    # desk, turned
  - {center: [14.6, 2.5], size: [0.6, 1.8]}             # cabinet
  - {center: [11.5, 8.0], size: [3.0, 1.2]}             # meeting table
  - {center: [2.0, 8.6], size: [1.2, 0.6]}              # desk
circles:
  - {center: [6.0, 5.0], radius: 0.2}                   # pillars in the corridor
  - {center: [10.0, 5.0], radius: 0.2}
start: [1.0, 5.0, 0.0]
