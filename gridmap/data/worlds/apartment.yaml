# The default world: an apartment of about 12 x 8 m (metres, centre lines of walls).
# Four rooms: living room (bottom left), bedroom (top left), a large hall with a
# dining table and a column, and a kitchen (top right), joined by doorways.
name: apartment
wall_thickness: 0.12
walls:
  # outer walls
  - {from: [0.0, 0.0], to: [12.0, 0.0], thickness: 0.2}
  - {from: [12.0, 0.0], to: [12.0, 8.0], thickness: 0.2}
  - {from: [12.0, 8.0], to: [0.0, 8.0], thickness: 0.2}
  - {from: [0.0, 8.0], to: [0.0, 0.0], thickness: 0.2}
  # x = 5: living room and bedroom to the hall, a doorway each
  - {from: [5.0, 0.0], to: [5.0, 2.2]}
  - {from: [5.0, 3.3], to: [5.0, 5.7]}
  - {from: [5.0, 6.8], to: [5.0, 8.0]}
  # y = 4.5: living room to bedroom
  - {from: [0.0, 4.5], to: [1.8, 4.5]}
  - {from: [2.9, 4.5], to: [5.0, 4.5]}
  # kitchen walls, a doorway to the hall on each side
  - {from: [8.5, 5.0], to: [9.9, 5.0]}
  - {from: [11.0, 5.0], to: [12.0, 5.0]}
  - {from: [8.5, 5.0], to: [8.5, 6.1]}
  - {from: [8.5, 7.2], to: [8.5, 8.0]}
boxes:
  - {center: [7.4, 2.0], size: [1.4, 0.8]}            # dining table
  - {center: [1.6, 6.9], size: [1.0, 0.7], yaw: 0.0}  # desk in the bedroom
circles:
  - {center: [10.4, 2.6], radius: 0.18}               # column
start: [6.5, 4.0, 0.0]
